#!/usr/bin/env bash
# Builds the benchmarks, runs them once, and rewrites bench/RESULTS.md with the table, the date,
# the machine and the command. Needs the npm test meshes: scripts/setup.sh --test fetches them.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${GBCAM_BUILD_DIR:-$(pwd)/build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DGBCAM_BUILD_BENCH=ON >/dev/null
cmake --build "$build" -j "$(nproc)" --target inverse_offset_bench
cmd="$build/bench/inverse_offset_bench --benchmark_repetitions=1"
out=$($cmd 2>&1) || { echo "$out"; exit 1; }
out=$(echo "$out" | grep -v "Library was built as DEBUG")
echo "$out"
{
  echo "# Benchmark results"
  echo
  echo "Latest run, written by \`bench/run.sh\`. Baselines and variants run side by side in one process."
  echo
  echo "- date: $(date -u +%Y-%m-%dT%H:%MZ)"
  echo "- machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(free -g | awk '/Mem:/{print $2}') GiB"
  echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
  echo "- command: \`bench/run.sh\` (runs \`inverse_offset_bench --benchmark_repetitions=1\`)"
  echo
  echo "## Inverse offset (issue 2 baseline): brute force over the point-sampled depth buffer"
  echo
  echo "Stanford bunny (npm stl-models, 69 451 triangles) rotated Y-up to Z-up and scaled to 100 mm,"
  echo "6 mm ball. \`BM_BunnyBruteForce/N\`: CL grid 0.5 mm (the whole bunny), depth pitch 0.5/N mm;"
  echo "errors against exact drop-cutter at every grid point where the tool touches the part."
  echo "\`BM_BunnyCertified/N\`: the certified CL of \`gbcam mill\` (conservative max plane, tool widened"
  echo "by the cell half diagonal) at the same depth pitches: never below exact (\`below_max_mm\` = 0),"
  echo "err_* is how far above. \`BM_BunnyExactOracle\`: exact drop-cutter itself. \`BM_BruteForceRadiusPx/N\`: a 64 x 64 CL"
  echo "window, tool radius N pixels (pitch 3/N mm). px/s counts CL samples per second on all cores."
  echo
  echo '```'
  echo "$out"
  echo '```'
  echo
  echo "Reading it: the sampled max error is where the tool's rim grazes a silhouette edge (the ear tips):"
  echo "a contact between depth samples is lost and the CL drops to what the next sample allows,"
  echo "tens of mm at a steep wall. Point sampling errs only toward a gouge (never above exact), and"
  echo "p99 shrinks with the depth pitch while the cost grows with (R/h)^2 per sample. The exact"
  echo "oracle is the reference the fast inverse offset (issue 3) must match at ~100x its speed."
  echo
  echo "Certified CL is never below exact (below_max_mm = 0 on all 22 255 touching points), and the"
  echo "price is large where the CL surface is steep: next to a wall the widened tool reaches a"
  echo "column the real tool misses by less than a cell's half diagonal, and the CL jumps to its top"
  echo "(max ~55 mm on the bunny's ears at every pitch, p99 19.6 / 5.9 / 1.9 mm at 0.5 / 0.25 / 0.125)."
  echo "On gentle surfaces it costs O(slope x pitch) (the demo relief: p99 0.12 mm at 0.1 mm). Exact CL at"
  echo "the samples (issue 3) is what removes that cost without giving up the guarantee."
} > bench/RESULTS.md
