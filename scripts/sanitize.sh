#!/usr/bin/env bash
# The sanitizer lane: scripts/test.sh runs it after the main suite (alone: scripts/sanitize.sh,
# after scripts/setup.sh --test). Two clang builds of the libraries and a subset of the suites:
#   build-asan/  AddressSanitizer + UndefinedBehaviorSanitizer (no recovery: any finding fails),
#                with libFuzzer coverage. Runs every fuzz target's ctest entries (each seed and
#                regression input once, then GBCAM_FUZZ_SECONDS of fresh fuzzing) and the suites
#                in ASAN_SUITES.
#   build-tsan/  ThreadSanitizer: the threaded kernels (the row bands of the exact inverse
#                offset, drop-cutter grids, rasterizers, the simulation) in TSAN_FILTER, on a
#                std::thread stand-in for oneTBB (tests/tsan/tbb/shim.h says why).
# Why a subset: a sanitizer build of everything costs about twice the normal build on CI's two
# cores, and CI's whole run must stay under 30 minutes; the subset covers every parser (fuzzed),
# every cutter and post (the independent references drive cam and postproc end to end) and the
# threaded kernels. Timings: README "Developers".
# GBCAM_SANITIZE_SKIP=1 skips the lane (a quick local run of scripts/test.sh).
# GBCAM_SANITIZE_FULL=1 runs all of it; without it (scripts/test.sh, CI) the lane is the ASan +
# UBSan build of the parsers and their fuzz targets, each target's corpus and a short fresh run:
# CI's 30 minutes hold the main build and suite and one small sanitized build, not three builds.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
if [ "${GBCAM_SANITIZE_SKIP:-0}" = 1 ]; then
  echo "[sanitize] skipped (GBCAM_SANITIZE_SKIP=1)"
  exit 0
fi
command -v clang++ >/dev/null || { echo "[sanitize] clang++ missing: scripts/setup.sh --test installs clang" >&2; exit 1; }
asan=${GBCAM_ASAN_BUILD_DIR:-$root/build-asan}
tsan=${GBCAM_TSAN_BUILD_DIR:-$root/build-tsan}
models=${GBCAM_BUILD_DIR:-$root/build}/_deps/stl-models
jobs=$(nproc)
# -O1 -g1: fast enough to run the suites, line tables for the reports; assertions stay on.
common=(-DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g1" -DGBCAM_BUILD_TESTS=ON
        -DGBCAM_REQUIRE_PEERS=ON "-DGBCAM_STL_MODELS_DIR=$models")

# Suites run under ASan + UBSan: every parser's own tests, the posts against the input and the
# independent cutter references. (The kill test runs in the main suite only: under ASan it would
# build the whole command line — renderer, machine link, CGAL — a second time, which CI's 30
# minutes cannot hold.) gbuf_tests
# runs its readers, rasterizer and image tests only: its brute-force CSG oracle tests take tens of
# CPU minutes under ASan (measured), and csg_fuzz covers that code.
ASAN_SUITES=(gbuf_tests csg_io_tests volume_tests postproc_tests postproc_reference_tests cam_reference_tests)
GBUF_FILTER='FormatFixed.*:Orient2d.*:StlReader.*:MissingFile.*:ObjReader.*:OffReader.*:PlyReader.*:MeshFormatSniffing.*:MeshReaders.*:MeshReadersVsOpenMesh.*:AnalyzeMesh.*:CapHoles.*:RenderMesh.*:Grid.*:RenderConservativeMax.*:ImageIo.*:LargeAlloc.*:*StlCorpus*'

# Threaded kernels under TSan (cam_threaded_tests: cam_tests' files with the threaded paths,
# built in the TSan build only; a filter over their test names).
TSAN_FILTER='ExactOffset.EqualsTheOracleOnRandomPartsForEveryCutter:ExactOffset.HardCasesAgainstTheOracle:ExactOffset.AWindowEqualsTheWholeGridThere:InverseOffset.*:CertifiedInverseOffset.*:Sweep.*:Simulate.PerMoveFiguresAreThoseOfTheSequentialSimulation:Simulate.RectangularPocketVolumeIsAnalytic'

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The same checks on fewer sample points where a test's reference is costly (cam_reference_tests).
export GBCAM_SANITIZER_LANE=1
t0=$(date +%s)
echo "[sanitize] ASan + UBSan build in $asan"
CXX=clang++ cmake -S "$root" -B "$asan" "${common[@]}" -DGBCAM_SANITIZE=address,undefined -DGBCAM_FUZZ=ON >/dev/null
full=${GBCAM_SANITIZE_FULL:-0}
if [ "$full" != 1 ]; then
  cmake --build "$asan" -j "$jobs" --target mesh_fuzz gcode_fuzz csg_fuzz nrrd_fuzz grbl_fuzz
  t1=$(date +%s)
  ctest --test-dir "$asan" -L fuzz -R "fuzz\.(mesh|gcode|csg|nrrd|grbl)\." --output-on-failure -j "$jobs"
  echo "[sanitize] passed (parsers only; GBCAM_SANITIZE_FULL=1 for the suites and TSan): build $((t1 - t0)) s, run $(($(date +%s) - t1)) s"
  exit 0
fi
cmake --build "$asan" -j "$jobs" --target "${ASAN_SUITES[@]}" mesh_fuzz gcode_fuzz csg_fuzz nrrd_fuzz app_toml_fuzz grbl_fuzz scene_fuzz
t1=$(date +%s)
ctest --test-dir "$asan" -L fuzz --output-on-failure -j "$jobs"
for s in "${ASAN_SUITES[@]}"; do
  echo "[sanitize] $s (ASan + UBSan)"
  filter='*'
  [ "$s" = gbuf_tests ] && filter=$GBUF_FILTER
  "$asan/tests/$s" --gtest_brief=1 "--gtest_filter=$filter"
done
t2=$(date +%s)

echo "[sanitize] TSan build in $tsan"
CXX=clang++ cmake -S "$root" -B "$tsan" "${common[@]}" -DGBCAM_SANITIZE=thread >/dev/null
cmake --build "$tsan" -j "$jobs" --target cam_threaded_tests
t3=$(date +%s)
# Debian's libtbb is not built with TSan: this build runs the kernels on the std::thread stand-in
# in tests/tsan/tbb (CMakeLists.txt), which TSan sees through. Nothing is suppressed.
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
  "$tsan/tests/cam_threaded_tests" --gtest_brief=1 "--gtest_filter=$TSAN_FILTER"
t4=$(date +%s)
echo "[sanitize] passed: ASan+UBSan build $((t1 - t0)) s, run $((t2 - t1)) s; TSan build $((t3 - t2)) s, run $((t4 - t3)) s"
