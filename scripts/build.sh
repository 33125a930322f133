#!/usr/bin/env bash
# Configures and builds one CMake preset (default: release) with two jobs and ccache.
# Build output goes to stderr so that stdout stays free for the program's own output.
set -euo pipefail
cd "$(dirname "$0")/.."
# ccache keys on paths relative to the checkout, so another clone of the project (CI's fresh
# clone) reuses what this one compiled.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=true
preset=${1:-release}
cmake --preset "$preset" >&2
cmake --build --preset "$preset" >&2
