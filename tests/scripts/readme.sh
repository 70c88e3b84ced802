#!/usr/bin/env bash
# Runs the README's command-line block, as a new user would, in an empty folder with the
# release binaries on PATH, and checks what it wrote.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
# The test step's build (the binaries come with the integration tests): one set of features, so
# after `cargo test --workspace --release` nothing is compiled again.
cargo test --workspace --release --no-run --quiet
block=$(awk '/^<!-- The block below is run by tests\/scripts\/readme.sh/ {on=1; next}
             on && /^```sh$/ {inside=1; next}
             inside && /^```$/ {exit}
             inside {print}' README.md)
[ -n "$block" ] || { echo "README.md: no command-line block after the marker"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
PATH="$root/target/release:$PATH" bash -euo pipefail -c "$block"
for f in reacher.mlcur panda.mlcur paths.npz planar/arms.png scored/results.json panda-scored.json; do
  [ -s "$f" ] || { echo "the README's commands did not write $f"; exit 1; }
done
python3 - <<'PY'
import json
rows = {r["method"]: r for r in json.load(open("panda-scored.json"))["rows"]}
mine = [r for m, r in rows.items() if m.startswith("panda.mlcur")]
assert mine and all(0.0 <= r["mode"]["collision_rate"] <= 1.0 for r in mine), rows.keys()
print("README commands: ok;", ", ".join(f'{m}: collisions {r["mode"]["collision_rate"]:.2f}' for m, r in rows.items()))
PY
