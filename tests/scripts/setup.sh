#!/usr/bin/env bash
# Installs everything the build and the tests need on a fresh machine. Idempotent: each step checks first.
set -euo pipefail
cd "$(dirname "$0")/../.."

log() { printf '[setup] %s\n' "$*"; }

# Cortex-M4F target for the firmware check crate (tests/firmware).
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
  log "adding rustup target thumbv7em-none-eabihf"
  rustup target add thumbv7em-none-eabihf
fi
for comp in rustfmt clippy llvm-tools; do
  if ! rustup component list --installed | grep -q "^${comp}"; then
    log "adding rustup component ${comp}"
    rustup component add "${comp}"
  fi
done

# The oldest Rust each published crate declares (its `rust-version`); the core's with the
# firmware target.
core_msrv=$(sed -n 's/^rust-version = "\(.*\)"/\1/p' mlcur-core/Cargo.toml)
train_msrv=$(sed -n 's/^rust-version = "\(.*\)"/\1/p' mlcur-train/Cargo.toml)
for msrv in "$core_msrv" "$train_msrv"; do
  if ! rustup toolchain list | grep -q "^${msrv}-"; then
    log "installing Rust ${msrv} (a published crate's minimum supported version)"
    rustup toolchain install "${msrv}" --profile minimal
  fi
done
if ! rustup target list --installed --toolchain "${core_msrv}" | grep -qx thumbv7em-none-eabihf; then
  rustup target add --toolchain "${core_msrv}" thumbv7em-none-eabihf
fi

# QEMU runs the firmware check (machine mps2-an386, semihosting).
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  log "installing Debian package qemu-system-arm"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq qemu-system-arm >/dev/null
fi
# Nightly and cargo-fuzz for the bounded fuzz run (tests/scripts/fuzz.sh).
if ! rustup toolchain list | grep -q '^nightly'; then
  log "installing the nightly toolchain (for cargo-fuzz)"
  rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  log "installing cargo-fuzz 0.13.2"
  cargo install cargo-fuzz --version 0.13.2 --locked --quiet
fi

# The Python package's build and test tools, in a virtual environment (tests/scripts/python.sh).
venv=.mlcur/venv
python_tools="maturin==1.16.0 numpy==2.4.6 pytest==9.2.0 scikit-learn==1.9.1"
if [ ! -f "$venv/.stamp-tools" ] || [ "$(cat "$venv/.stamp-tools")" != "$python_tools" ]; then
  log "creating $venv with $python_tools (PyPI)"
  python3 -m venv "$venv"
  # Word splitting on purpose: one argument per package.
  # shellcheck disable=SC2086
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check $python_tools
  echo "$python_tools" > "$venv/.stamp-tools"
fi

# MuJoCo and the Panda model for mlcur-sim.
bash tests/scripts/mujoco.sh
log "ok"
