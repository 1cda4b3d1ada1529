#!/usr/bin/env bash
# The test suite: install (test peers included), build, run every test through ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --test
build=${GBCAM_BUILD_DIR:-$(pwd)/build}
python3 tools/check_layering.py
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
# The sanitizer lane: ASan + UBSan (with the fuzz targets' short runs) and TSan on a subset.
scripts/sanitize.sh
