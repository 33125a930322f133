#!/usr/bin/env bash
# Regenerates the screenshots of docs/user-guide.md with `skinstudio gui --screenshot` (offscreen,
# with private settings and caches so that nothing of the user's shows).
#   scripts/screenshots.sh [build/release/app/skinstudio]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$root/build/release/app/skinstudio}"
out="$root/docs/images"
home="$(mktemp -d)"
trap 'rm -rf "$home"' EXIT
mkdir -p "$out"
export QT_QPA_PLATFORM=offscreen XDG_CONFIG_HOME="$home/config" XDG_DATA_HOME="$home/data" \
  XDG_CACHE_HOME="$home/cache" XDG_RUNTIME_DIR="$home/run" HOME="$home"
mkdir -p -m 700 "$XDG_RUNTIME_DIR"
shot() {
  local name="$1"
  shift
  "$bin" gui --size 1280x800 "$@" --screenshot "$out/$name.png" >/dev/null 2>"$home/log" ||
    { cat "$home/log" >&2; exit 1; }
  echo "screenshots: $out/$name.png"
}
shot fit --demo --view fit
shot inspect --demo --fit Draft --view inspect
shot compare --demo --fit Draft --view compare
shot compare-w27 --demo --fit Draft --view compare --light W27
shot calibration --demo --calibrate --view calibration
shot antera --view antera
shot capture --sessions "$home/sessions" --capture --subject S001 --view capture
shot capture-session --sessions "$home/sessions" --capture --subject S002 --fit-views Draft \
  --view inspect
shot render --demo --fit Draft --view render --light W27 --render --led-row
