#!/usr/bin/env bash
# Installs exactly the Debian 12 packages that skinstudio's build and tests need.
# Idempotent: does nothing when everything is present. Works as root or through sudo.
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build ccache pkg-config clang-format
  # core: linear algebra, images, JSON
  libeigen3-dev libopencv-dev libopenimageio-dev nlohmann-json3-dev libnanoflann-dev
  # calibration: OpenCV's ColorChecker detector (mcc, from opencv_contrib)
  libopencv-contrib-dev
  # OpenImageIO's CMake package file references its tools and Imath's Python module
  openimageio-tools python3-imath
  # hardware and ui: Qt 6 (Core, Widgets, Test)
  qt6-base-dev
  # packaging: the icon's PNG sizes are rendered from its SVG at build time
  qt6-svg-dev
  # hardware: the LED controller's USB CDC serial and vendor-class (libusb) transports
  qt6-serialport-dev libusb-1.0-0-dev
  # hardware: the camera rig (libgphoto2 2.5.30; the PTP/IP emulator is the project's own)
  libgphoto2-dev
  # tests: the libusb path against an emulated device inside a umockdev testbed
  umockdev libumockdev-dev
  # tests: the protocol parser's fuzz target (libFuzzer)
  clang libclang-rt-14-dev
  # packaging and its test: dpkg-shlibdeps for the .deb's dependencies, Debian's package checker,
  # and the desktop's own validators for the desktop entry, the AppStream metadata and MIME types
  dpkg-dev desktop-file-utils appstream shared-mime-info lintian
  # tests: GIO's `gio info`, to check the MIME types as GNOME's file manager sees them
  libglib2.0-bin
  # tests: colord's CGATS copies of the CIE tables are read back against the shipped ones
  colord-data
  # tests: `batch slurm` against a private single-node Slurm cluster (Slurm 22.05 with munge)
  slurmctld slurmd slurm-client munge
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present" >&2
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  SUDO=()
elif command -v sudo >/dev/null 2>&1; then
  SUDO=(sudo)
else
  echo "install-deps: need root or sudo to install: ${missing[*]}" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
"${SUDO[@]}" apt-get update -qq >&2
"${SUDO[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
