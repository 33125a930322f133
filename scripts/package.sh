#!/usr/bin/env bash
# Builds the Debian package: installs missing dependencies, builds the Release preset, and runs
# CPack's DEB generator (dependencies from dpkg-shlibdeps). Prints the .deb's path on stdout.
#   scripts/package.sh [--homepage URL] [--screenshot-url URL] [--maintainer 'Name <email>']
#                      [--output DIR]
#   --homepage URL        the project's web page (AppStream and the Debian Homepage field)
#   --screenshot-url URL  where docs/images is published: the AppStream metainfo lists the user
#                         guide's screenshots under it, and they are copied beside the .deb
#                         (package/screenshots/) for upload
#   --maintainer TEXT     the Debian Maintainer field (default: The skinstudio developers)
#   --output DIR          where the .deb goes (default: build/release/package)
# Install it with: sudo apt install ./skinstudio_VERSION_amd64.deb
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
homepage="" screenshots="" maintainer="The skinstudio developers" output=""
while [ $# -gt 0 ]; do
  case "$1" in
    --homepage) homepage="${2:?--homepage needs a URL}"; shift 2 ;;
    --screenshot-url) screenshots="${2:?--screenshot-url needs a URL}"; shift 2 ;;
    --maintainer) maintainer="${2:?--maintainer needs a value}"; shift 2 ;;
    --output) output="${2:?--output needs a folder}"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "package.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for url in "$homepage" "$screenshots"; do
  if [ -n "$url" ] && ! [[ "$url" =~ ^https?:// ]]; then
    echo "package.sh: '$url' is not an http(s) address" >&2
    exit 2
  fi
done

"$root/scripts/install-deps.sh"
cd "$root"
# Every run sets all three, so that the build tree records what this package was made with.
cmake --preset release -DSKIN_HOMEPAGE_URL="$homepage" -DSKIN_SCREENSHOT_BASE_URL="$screenshots" \
  -DSKIN_PACKAGE_MAINTAINER="$maintainer" >&2
"$root/scripts/build.sh" release
dest="${output:-$root/build/release/package}"
mkdir -p "$dest"
# CPack stages into a folder of its own; only a finished .deb is moved into place.
stage="$(mktemp -d "$root/build/release/package-stage.XXXXXX")"
trap 'rm -rf "$stage"' EXIT
cpack --config "$root/build/release/CPackConfig.cmake" -B "$stage" >&2
deb="$(find "$stage" -maxdepth 1 -name '*.deb' -print -quit)"
[ -n "$deb" ] || { echo "package.sh: CPack made no .deb" >&2; exit 1; }
mv -f "$deb" "$dest/"
if [ -n "$screenshots" ]; then
  mkdir -p "$dest/screenshots"
  # The pictures the metainfo names (packaging/make_metainfo.cmake chooses them).
  metainfo="$root/build/release/packaging/org.skinstudio.skinstudio.metainfo.xml"
  for name in $(grep -o '<image[^>]*>[^<]*' "$metainfo" | sed 's|.*/||'); do
    cp "$root/docs/images/$name" "$dest/screenshots/"
  done
  echo "package.sh: upload $dest/screenshots/ to $screenshots" >&2
fi
echo "$dest/$(basename "$deb")"
