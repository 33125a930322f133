#!/usr/bin/env bash
# Installs the .deb on a fresh Debian 12: debootstraps a minimal bookworm into a temporary folder,
# installs the package there with apt (which resolves its dependencies from Debian's archive),
# and runs the installed skinstudio: a capture with the emulated rig, a headless fit, a
# reconstruction and a GUI screenshot. Needs root and network access to the Debian mirror; takes
# a few minutes. Not part of the test suite (test_package checks the package on this machine).
#   scripts/check-package-debian12.sh [--deb FILE] [--mirror URL] [--keep]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
deb="" mirror="http://deb.debian.org/debian" keep=0
while [ $# -gt 0 ]; do
  case "$1" in
    --deb) deb="${2:?--deb needs a file}"; shift 2 ;;
    --mirror) mirror="${2:?--mirror needs a URL}"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "check-package-debian12.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ "$(id -u)" -ne 0 ]; then
  echo "check-package-debian12.sh: needs root (debootstrap and chroot)" >&2
  exit 1
fi
if ! command -v debootstrap >/dev/null 2>&1; then
  echo "check-package-debian12.sh: installing debootstrap" >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap >&2
fi
[ -n "$deb" ] || deb="$("$root/scripts/package.sh")"
[ -f "$deb" ] || { echo "check-package-debian12.sh: $deb: no such file" >&2; exit 1; }

target="$(mktemp -d /var/tmp/skinstudio-debian12.XXXXXX)"
cleanup() {
  umount "$target/dev/pts" 2>/dev/null || true
  umount "$target/proc" 2>/dev/null || true
  if [ "$keep" -eq 0 ]; then rm -rf --one-file-system "$target"; else echo "kept $target" >&2; fi
}
trap cleanup EXIT
step() { echo "== $*" >&2; }

step "debootstrap bookworm (minbase) into $target"
debootstrap --variant=minbase bookworm "$target" "$mirror" >"$target.log" 2>&1 ||
  { tail -20 "$target.log" >&2; exit 1; }
rm -f "$target.log"
mount -t proc proc "$target/proc"
# The emulated LED controller is served on a pseudo-terminal.
mount -t devpts devpts "$target/dev/pts" -o newinstance,ptmxmode=0666
[ -e "$target/dev/ptmx" ] || ln -s pts/ptmx "$target/dev/ptmx"
cp /etc/resolv.conf "$target/etc/resolv.conf"
cp "$deb" "$target/tmp/"
name="$(basename "$deb")"

step "apt install ./$name"
chroot "$target" /bin/sh -c "export DEBIAN_FRONTEND=noninteractive; apt-get update -qq &&
  apt-get install -y -qq --no-install-recommends /tmp/$name" >&2

step "the installed skinstudio"
chroot "$target" /bin/sh -eu -c '
  export HOME=/tmp/home XDG_CACHE_HOME=/tmp/cache XDG_RUNTIME_DIR=/tmp/runtime QT_QPA_PLATFORM=offscreen
  mkdir -p $HOME $XDG_CACHE_HOME && mkdir -m 700 -p $XDG_RUNTIME_DIR && cd /tmp
  skinstudio --version
  skinstudio capture session -o /tmp/session --emulate-count 2 --emulate-size 96x64 --json >/tmp/capture.json
  skinstudio capture verify /tmp/session --json
  skinstudio simulate capture-pair --subject patch --size 48x32 -o /tmp/shots --json >/dev/null
  skinstudio lut build --condition led-sphere --bins 32,4,32,2 -o /tmp/led.skinlut --json >/dev/null
  skinstudio fit --broadband /tmp/shots/broadband.exr --blue-mix /tmp/shots/blue-mix.exr \
    --lut /tmp/led.skinlut --white-level 0.8 -o /tmp/maps.exr --json
  skinstudio reconstruct /tmp/maps.exr --illuminant D65 -o /tmp/d65.png --json
  skinstudio gui /tmp/maps.exr --screenshot /tmp/gui.png --size 1280x960 --json 2>/dev/null
  test -f /usr/share/applications/org.skinstudio.skinstudio.desktop
  test -f /usr/lib/udev/rules.d/70-skinstudio-led.rules
  test -f /usr/share/man/man1/skinstudio.1.gz
'
echo >&2
step "ok: $name installs and runs on a fresh Debian 12"
