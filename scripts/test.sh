#!/usr/bin/env bash
# Installs dependencies, builds, and runs the whole test suite with CTest.
#   scripts/test.sh                 Release build, warnings as errors
#   scripts/test.sh --preset asan   AddressSanitizer + UndefinedBehaviorSanitizer
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
preset=release
while [ $# -gt 0 ]; do
  case "$1" in
    --preset) preset="$2"; shift 2 ;;
    --preset=*) preset="${1#--preset=}"; shift ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$preset"
cd "$root"
ctest --preset "$preset" -j2
