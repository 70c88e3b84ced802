#!/usr/bin/env bash
# Every test of the project: formatting, lints, docs, the no_std build, unit/property/end-to-end
# tests (including the firmware under QEMU), and the firmware figures. Installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/../.."

bash tests/scripts/setup.sh

# Each step says when it starts (seconds since the command began), for finding slow steps.
step() { printf '\n== [%s s] %s\n' "$SECONDS" "$*"; }
# Free space on the build's disk: a full disk fails a build far from its cause, so say it up front.
free_space() { printf '[disk] %s free on the build disk\n' "$(df -h --output=avail . | tail -1 | tr -d ' ')"; }
# A throwaway CI machine keeps no cache between runs: a folder no later step reads is dropped.
ci_drop() { if [ -n "${CI:-}" ]; then rm -rf "$@"; fi; }

free_space

step "format"
cargo fmt --all -- --check
(cd tests/firmware && cargo fmt -- --check)
(cd tests/fuzz && cargo fmt -- --check)

step "clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
# The Python package's native module (behind the python feature).
PYO3_PYTHON="$PWD/.mlcur/venv/bin/python" cargo clippy -p mlcur-train --features python --lib --quiet -- -D warnings
(cd tests/firmware && cargo clippy --release --quiet -- -D warnings)
cargo clippy -p mlcur-core --example firmware --target thumbv7em-none-eabihf --quiet -- -D warnings

step "docs"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
# The core as firmware sees it: without the host feature.
RUSTDOCFLAGS="-D warnings" cargo doc -p mlcur-core --no-deps --no-default-features --quiet
# No link in the Markdown docs may point outside the repository, or to a file that is not there.
bash tests/scripts/links.sh

step "mlcur-core builds for thumbv7em-none-eabihf (no_std), with defmt, and its firmware example"
cargo build -p mlcur-core --target thumbv7em-none-eabihf --release --quiet
cargo build -p mlcur-core --target thumbv7em-none-eabihf --release --features defmt --quiet
# The example links with cortex-m-rt's script and the example's memory.x; the flags reach only it.
cargo rustc -p mlcur-core --example firmware --target thumbv7em-none-eabihf --release --quiet -- \
  -C link-arg=-Tlink.x -L "native=$PWD/mlcur-core/examples"
# On the host the same loop runs against a simulated board and checks what it commands.
cargo run -p mlcur-core --example firmware --release --quiet

step "the declared minimum Rust versions build the published crates"
core_msrv=$(sed -n 's/^rust-version = "\(.*\)"/\1/p' mlcur-core/Cargo.toml)
train_msrv=$(sed -n 's/^rust-version = "\(.*\)"/\1/p' mlcur-train/Cargo.toml)
# Its own target folder: another compiler's artefacts would evict the main build's.
msrv_target="$PWD/target/msrv"
CARGO_TARGET_DIR="$msrv_target" cargo "+$core_msrv" check -p mlcur-core --target thumbv7em-none-eabihf --features defmt --quiet
CARGO_TARGET_DIR="$msrv_target" cargo "+$core_msrv" check -p mlcur-core --features host --quiet
ci_drop "$msrv_target"
# The trainer's minimum version builds it in the next step: the package verification runs on it.

step "the published crates package (cargo package, with verification, on the trainer's minimum Rust)"
# Verifying the trainer builds the packaged core as a registry crate, which Cargo keeps by its
# version alone (the extracted source and the build): a later run with a changed core but the
# same version would reuse both. Drop them first; the build has its own folder for that.
verify_target="$PWD/target/package-verify"
rm -rf "${CARGO_HOME:-$HOME/.cargo}"/registry/src/-*/mlcur-core-*
if [ -d "$verify_target" ]; then cargo clean -p mlcur-core --target-dir "$verify_target" --quiet; fi
# Verification builds in the dev profile; nothing reads its debug info, which takes much disk.
CARGO_PROFILE_DEV_DEBUG=false CARGO_TARGET_DIR="$verify_target" \
  cargo "+$train_msrv" package -p mlcur-core -p mlcur-train --allow-dirty --quiet
ci_drop "$verify_target"

step "tests"
cargo test --workspace --release

step "the README's command-line block"
bash tests/scripts/readme.sh

step "the Python package (maturin, pytest)"
bash tests/scripts/python.sh

step "firmware figures (BENCHMARKS.md)"
# The binary of the test step's build (`cargo run -p mlcur-tests` would resolve other features
# and compile mlcur-train again).
cargo test --workspace --release --no-run --quiet
target/release/firmware-report

free_space
step "fuzzing (bounded: FUZZ_SECONDS per target, default 10)"
FUZZ_SECONDS="${FUZZ_SECONDS:-10}" bash tests/scripts/fuzz.sh
free_space
