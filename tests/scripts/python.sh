#!/usr/bin/env bash
# The Python package: built by maturin into the virtual environment setup.sh made (.mlcur/venv),
# then its tests, which compare it with the mlcur-train CLI byte for byte.
set -euo pipefail
cd "$(dirname "$0")/../.."

venv="$PWD/.mlcur/venv"
[ -x "$venv/bin/maturin" ] || bash tests/scripts/setup.sh
# The CLI the tests compare with, from the test step's build (a build of mlcur-train alone would
# resolve other features and compile much of it again).
cargo test --workspace --release --no-run --quiet
(cd mlcur-train && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --quiet)
MLCUR_TRAIN_BIN="$PWD/target/release/mlcur-train" "$venv/bin/python" -m pytest mlcur-train/python/tests -q
