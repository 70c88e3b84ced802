#!/usr/bin/env bash
# The Python package: built by maturin into the virtual environment setup.sh made (.mlcur/venv),
# then its tests, which compare it with the mlcur-train CLI byte for byte.
set -euo pipefail
cd "$(dirname "$0")/../.."

venv="$PWD/.mlcur/venv"
[ -x "$venv/bin/maturin" ] || bash tests/scripts/setup.sh
cargo build --release --quiet -p mlcur-train
(cd mlcur-train && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --quiet)
MLCUR_TRAIN_BIN="$PWD/target/release/mlcur-train" "$venv/bin/python" -m pytest mlcur-train/python/tests -q
