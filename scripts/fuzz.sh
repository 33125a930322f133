#!/usr/bin/env bash
# Fuzzes every libFuzzer target of the asan build (tests/fuzz) for a bounded time each, one after
# the other, and prints one line per target with its executions; fails on any crash, leak,
# timeout, out-of-memory or sanitizer report.
#   scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 10)
# Builds nothing: run `scripts/build.sh asan` first (`scripts/test.sh --preset asan` does). Each
# target's corpus grows in build/asan/fuzz/NAME/corpus (seeded from tests/fuzz/corpus/NAME and
# tests/fuzz/regressions/NAME); a failing input is left as build/asan/fuzz/NAME/crash-* (or leak-,
# timeout-, oom-) with the fuzzer's log beside it: add it to tests/fuzz/regressions/NAME/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${1:-10}"
case "$seconds" in '' | *[!0-9]* | 0)
  echo "fuzz.sh: SECONDS_PER_TARGET must be a whole number > 0, got '$seconds'" >&2
  exit 2
  ;;
esac
list="$root/build/asan/tests/fuzz/fuzz_targets.txt"
if [ ! -s "$list" ]; then
  echo "fuzz.sh: $list is missing: build the asan preset first (scripts/build.sh asan)" >&2
  exit 2
fi
# The test preset's sanitizer options (CMakePresets.json), unless the caller set their own.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$root/tests/lsan.supp}"
export QT_QPA_PLATFORM=offscreen
failed=()
total=0
while read -r name exe maxlen; do
  out="$root/build/asan/fuzz/$name"
  mkdir -p "$out/corpus"
  rm -f "$out"/crash-* "$out"/leak-* "$out"/timeout-* "$out"/oom-* "$out"/slow-unit-*
  seeds=("$root/tests/fuzz/corpus/$name")
  [ -d "$root/tests/fuzz/regressions/$name" ] && seeds+=("$root/tests/fuzz/regressions/$name")
  log="$out/fuzz.log"
  status=0
  # -timeout: one input taking longer is a hang; -rss_limit_mb: a runaway allocation is a finding.
  "$exe" -max_total_time="$seconds" -max_len="$maxlen" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$out/" "$out/corpus" "${seeds[@]}" >"$log" 2>&1 ||
    status=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)
  corpus=$(find "$out/corpus" -type f | wc -l)
  total=$((total + ${runs:-0}))
  artifact=$(find "$out" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
    -o -name 'oom-*' \) | head -1)
  if [ "$status" -ne 0 ] || [ -n "$artifact" ]; then
    echo "fuzz: $name: FAILED (exit $status) after ${runs:-?} executions; input: ${artifact:-none}" \
      "log: $log"
    grep -m1 -E 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|terminate called|uncaught exception' \
      "$log" | sed 's/^/fuzz:   /' || true
    grep -m6 -E '^ +#[0-9]+ ' "$log" | sed 's/^/fuzz:   /' || true
    failed+=("$name")
  else
    echo "fuzz: $name: ${runs:-0} executions in ${seconds} s, corpus $corpus, peak ${rss:-?} MB: ok"
  fi
done <"$list"
if [ "${#failed[@]}" -gt 0 ]; then
  echo "fuzz: ${#failed[@]} target(s) failed: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz: all $(wc -l <"$list") targets clean, $total executions in all" >&2
