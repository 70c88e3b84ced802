#!/usr/bin/env bash
# Every test of the project: formatting, lints, docs, the no_std build, unit/property/end-to-end
# tests (including the firmware under QEMU), and the firmware figures. Installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/../.."

bash tests/scripts/setup.sh

step() { printf '\n== %s\n' "$*"; }

step "format"
cargo fmt --all -- --check
(cd tests/firmware && cargo fmt -- --check)
(cd tests/fuzz && cargo fmt -- --check)

step "clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
# The Python package's native module (behind the python feature).
PYO3_PYTHON="$PWD/.mlcur/venv/bin/python" cargo clippy -p mlcur-train --features python --lib --quiet -- -D warnings
(cd tests/firmware && cargo clippy --release --quiet -- -D warnings)

step "docs"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
# The core as firmware sees it: without the host feature.
RUSTDOCFLAGS="-D warnings" cargo doc -p mlcur-core --no-deps --no-default-features --quiet

step "mlcur-core builds for thumbv7em-none-eabihf (no_std)"
cargo build -p mlcur-core --target thumbv7em-none-eabihf --release --quiet

step "tests"
cargo test --workspace --release

step "the Python package (maturin, pytest)"
bash tests/scripts/python.sh

step "firmware figures (BENCHMARKS.md)"
cargo run --release --quiet -p mlcur-tests --bin firmware-report

step "fuzzing (bounded: FUZZ_SECONDS per target, default 10)"
FUZZ_SECONDS="${FUZZ_SECONDS:-10}" bash tests/scripts/fuzz.sh
