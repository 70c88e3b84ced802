#!/usr/bin/env bash
# A bounded fuzz run of every target (cargo-fuzz, libFuzzer, nightly): the seed corpus (valid
# files) and every kept crash regression are replayed first, then new inputs are explored for
# FUZZ_SECONDS (default 12) per target. The targets assert properties, not only "no panic":
# decoded models evaluate to finite numbers, rejected decodes leave the model unchanged, encode
# and decode round-trip to the same bytes, and what the readers build is fitted. New corpus
# entries go to .mlcur/fuzz (not the repository); a crash fails the run and leaves its input in
# tests/fuzz/artifacts to be kept as a regression. An input that runs longer than 10 s counts as
# a failure (a hang). Inputs may reach 64 KiB and input lengths are not ramped up slowly
# (-len_control=0), so bombs and long headers are in reach; the reader targets run under a 64
# MiB memory limit of their own, far below libFuzzer's RSS limit. No sanitizer: the code under
# test is safe Rust (unsafe is forbidden), so what can go wrong is a panic, an abort, a hang or
# a huge allocation, which libFuzzer catches without one, and the build is twice as fast.
#
# Targets may be named as arguments (default: all). FUZZ_RUNS stops each target after that many
# executions instead (FUZZ_SECONDS then caps the time). The run recorded in BENCHMARKS.md,
# "Fuzzing": FUZZ_RUNS=10000000 FUZZ_SECONDS=3600 tests/scripts/fuzz.sh decode_model ...
set -euo pipefail
cd "$(dirname "$0")/../.."

seconds="${FUZZ_SECONDS:-12}"
targets=(decode_model decode_payload decode_structured decode_host_model read_npy read_npz read_csv check_clearance)
if [ "$#" -gt 0 ]; then targets=("$@"); fi
runs_flag=()
if [ -n "${FUZZ_RUNS:-}" ]; then runs_flag=(-runs="$FUZZ_RUNS"); fi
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
      -- -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -len_control=0 -print_final_stats=1 "${runs_flag[@]}" >"$log" 2>&1; then
    tail -30 "$log"
    echo "fuzz target $t FAILED: see tests/fuzz/artifacts/$t" >&2
    exit 1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$' || true)
  cov=$(grep -o 'DONE *cov: [0-9]* ft: [0-9]*' "$log" | tail -1 | sed 's/DONE *//' || true)
  printf '| %s | %s s | %s executions | %s | properties hold |\n' "$t" "$seconds" "${runs:-?}" "${cov:-?}"
done
