#!/usr/bin/env bash
# Builds the LED protocol fuzz target with clang's libFuzzer and runs it for a bounded time.
#   scripts/fuzz.sh [SECONDS]   (default 60)
# The corpus grows in build/fuzz/corpus (seeded from tests/fuzz/corpus); a crash leaves its input
# in build/fuzz/ and fails the script.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${1:-60}"
case "$seconds" in ''|*[!0-9]*) echo "fuzz.sh: SECONDS must be a whole number, got '$seconds'" >&2; exit 2 ;; esac
out="$root/build/fuzz"
mkdir -p "$out/corpus"
cp -n "$root"/tests/fuzz/corpus/* "$out/corpus/" 2>/dev/null || true
clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -I"$root" -o "$out/fuzz_led_protocol" \
  "$root/tests/fuzz/fuzz_led_protocol.cpp" \
  "$root/hardware/led/protocol.cpp" "$root/hardware/led/firmware.cpp" "$root/core/util/error.cpp"
cd "$out"
./fuzz_led_protocol -max_total_time="$seconds" -max_len=2048 -print_final_stats=1 corpus
