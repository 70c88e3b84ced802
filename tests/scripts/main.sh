#!/usr/bin/env bash
# The main job, end to end, on a fresh machine: install what is needed, build the model file and
# evaluate it with mlcur-core (the firmware's f32 code path), printing the trajectory.
set -euo pipefail
cd "$(dirname "$0")/../.."

bash tests/scripts/setup.sh
cargo run --release --quiet -p mlcur-train -- demo "$@"
