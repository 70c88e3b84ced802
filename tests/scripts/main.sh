#!/usr/bin/env bash
# The main job, end to end, on a fresh machine: install what is needed (MuJoCo 3.17.0 and the
# Franka Panda included), generate the Panda obstacle demonstrations in MuJoCo, fit ProMPs and
# ML-Cur / EM / k-NN, write models/panda-obstacles.mlcur (the paper's 12 components) and
# models/panda-obstacles-k24.mlcur (the model behind the firmware's collision check), play every
# method's f32 trajectories (through mlcur-core, the firmware's code path) back in MuJoCo, print
# the table.
set -euo pipefail
cd "$(dirname "$0")/../.."

bash tests/scripts/setup.sh
cargo run --release --quiet -p mlcur-sim -- panda --out out/panda --ship models/panda-obstacles.mlcur \
  --ship-checked models/panda-obstacles-k24.mlcur "$@"
