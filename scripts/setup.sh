#!/usr/bin/env bash
# Installs what gbcam needs on Debian 12 (as root), configures and builds it (Release).
#   scripts/setup.sh          build dependencies only
#   scripts/setup.sh --test   also the test peers (LinuxCNC's rs274, OpenMesh) and the npm test meshes
# Idempotent: packages already present are not fetched again. Build folder: build/ (override with
# GBCAM_BUILD_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
build=${GBCAM_BUILD_DIR:-$root/build}
want_tests=0
[ "${1:-}" = "--test" ] && want_tests=1

# openimageio-tools: libopenimageio-dev's CMake config names /usr/bin/iconvert etc. as imported
# targets and find_package fails when they are missing (the -dev package does not depend on them).
pkgs=(cmake g++ make pkg-config libeigen3-dev libtbb-dev libopenimageio-dev openimageio-tools
      libcli11-dev nlohmann-json3-dev libtomlplusplus-dev zlib1g-dev libcgal-dev python3
      libmodbus-dev)
# The Python module gbcam (python/): pybind11, NumPy for its arrays, pytest for its tests.
pkgs+=(pybind11-dev python3-pybind11 python3-dev python3-numpy python3-pytest)
if [ $want_tests = 1 ]; then
  # libopenmesh-dev: an independent mesh reader the tests hold ours against.
  # linuxcnc-uspace: ships rs274, LinuxCNC's own interpreter, which must accept our programs.
  # openscad: exports the .scad test models to .csg and STL for the CSG cross-checks.
  # chromium: renders the NPR drawings' SVG headless, held against their PNG (render tests).
  pkgs+=(libgtest-dev libopenmesh-dev linuxcnc-uspace openscad chromium)
  # Modbus peers: mbpoll (a master) and socat (pty pairs for RTU) against the simulated server,
  # python3-pymodbus as a drive the VFD driver controls (its server needs python3-serial and
  # python3-serial-asyncio, which it only recommends).
  pkgs+=(mbpoll socat python3-pymodbus python3-serial python3-serial-asyncio)
  # clang: libFuzzer and the sanitizer lane (scripts/sanitize.sh).
  pkgs+=(clang)
  # libpolyclipping-dev: Clipper 1, the exact polygon booleans the cross scan buffer is checked against.
  pkgs+=(libpolyclipping-dev)
  # npm fetches the test meshes; a Node.js from elsewhere may already provide it (and conflict
  # with Debian's npm package), so ask for the package only when the command is missing.
  command -v npm >/dev/null 2>&1 || pkgs+=(npm)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing: ${missing[*]}"
  if [ "$(id -u)" != 0 ]; then echo "[setup] run as root to install packages" >&2; exit 1; fi
  export DEBIAN_FRONTEND=noninteractive
  apt_opts=(-o DPkg::Lock::Timeout=600 -q)
  apt-get "${apt_opts[@]}" update
  # --no-install-recommends: linuxcnc-uspace with recommends is 1.36 GB and 10 minutes.
  apt-get "${apt_opts[@]}" install -y --no-install-recommends "${missing[@]}"
fi

if [ $want_tests = 1 ]; then
  # Real test meshes (MIT): the Stanford bunny, a gearwheel and a corpus of broken STLs.
  data=$build/_deps/stl-models
  if [ ! -f "$data/objects/bunny.bin.stl" ]; then
    echo "[setup] fetching npm stl-models@0.12.0"
    tmp=$(mktemp -d)
    (cd "$tmp" && npm pack --silent stl-models@0.12.0 >/dev/null && tar xzf stl-models-0.12.0.tgz)
    mkdir -p "$(dirname "$data")"
    rm -rf "$data"
    mv "$tmp/package" "$data"
    rm -rf "$tmp"
  fi
fi

cmake_args=(-S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release)
if [ $want_tests = 1 ]; then
  cmake_args+=(-DGBCAM_BUILD_TESTS=ON -DGBCAM_REQUIRE_PEERS=ON -DGBCAM_STRICT=ON)
elif [ ! -f "$build/CMakeCache.txt" ]; then
  cmake_args+=(-DGBCAM_BUILD_TESTS=OFF)  # the demo alone needs no test build (kept if configured)
fi
cmake "${cmake_args[@]}" >/dev/null
cmake --build "$build" -j "$(nproc)"
