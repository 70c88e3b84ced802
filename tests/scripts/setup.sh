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

# MuJoCo and the Panda model for mlcur-sim.
bash tests/scripts/mujoco.sh
log "ok"
