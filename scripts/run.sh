#!/usr/bin/env bash
# Quick start: installs missing dependencies, builds Release, runs `skinstudio ARGS` (no ARGS:
# the desktop application, which offers the demo).
#   scripts/run.sh --version
#   scripts/run.sh color delta-e 50 2.6772 -79.7751 50 0 -82.7485
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install-deps.sh"
log="$(mktemp)"
if ! "$root/scripts/build.sh" release >"$log" 2>&1; then
  cat "$log" >&2
  rm -f "$log"
  echo "run.sh: build failed" >&2
  exit 1
fi
rm -f "$log"
exec "$root/build/release/app/skinstudio" "$@"
