#!/usr/bin/env bash
# A short, bounded fuzz run of every target (cargo-fuzz, libFuzzer, nightly): the seed corpus and
# every kept crash regression are replayed first, then new inputs are explored for FUZZ_SECONDS
# (default 12) per target. New corpus entries go to .mlcur/fuzz (not the repository); a crash
# fails the run and leaves its input in tests/fuzz/artifacts to be kept as a regression. An input
# that runs longer than 10 s counts as a failure (a hang). No sanitizer: the code under test is
# safe Rust (unsafe is forbidden), so what can go wrong is a panic, an abort, a hang or a huge
# allocation, which libFuzzer catches without one, and the build is twice as fast.
set -euo pipefail
cd "$(dirname "$0")/../.."

seconds="${FUZZ_SECONDS:-12}"
targets=(decode_model decode_payload read_npy read_npz read_csv check_clearance)
mkdir -p .mlcur/fuzz
if ! cargo +nightly fuzz build --fuzz-dir tests/fuzz --sanitizer none >.mlcur/fuzz/build.log 2>&1; then
  tail -40 .mlcur/fuzz/build.log
  exit 1
fi
for t in "${targets[@]}"; do
  work=".mlcur/fuzz/$t"
  mkdir -p "$work"
  log=".mlcur/fuzz/$t.log"
  if ! cargo +nightly fuzz run --fuzz-dir tests/fuzz --sanitizer none "$t" "$work" "tests/fuzz/corpus/$t" "tests/fuzz/regressions/$t" \
      -- -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 -max_len=4096 -print_final_stats=1 >"$log" 2>&1; then
    tail -30 "$log"
    echo "fuzz target $t FAILED: see tests/fuzz/artifacts/$t" >&2
    exit 1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$' || true)
  printf '| %s | %s s | %s executions | no panic |\n' "$t" "$seconds" "${runs:-?}"
done
