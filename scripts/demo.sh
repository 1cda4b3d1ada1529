#!/usr/bin/env bash
# The main job: install, build, then `gbcam demo` on the built-in sample part.
# Output folder: out/demo (or the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build=${GBCAM_BUILD_DIR:-$(pwd)/build}
"$build/app/gbcam" demo --out "${1:-out/demo}"
