#!/usr/bin/env bash
# Builds the benchmarks, runs them once, and rewrites bench/RESULTS.md with the table, the date,
# the machine and the command. Needs the npm test meshes: scripts/setup.sh --test fetches them.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${GBCAM_BUILD_DIR:-$(pwd)/build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DGBCAM_BUILD_BENCH=ON >/dev/null
cmake --build "$build" -j "$(nproc)" --target inverse_offset_bench sweep_bench exact_offset_bench csg_bench arcfit_bench mesh_sampler_bench render_bench xscan_bench
cmd="$build/bench/inverse_offset_bench --benchmark_repetitions=1"
out=$($cmd 2>&1) || { echo "$out"; exit 1; }
out=$(echo "$out" | grep -v "Library was built as DEBUG")
echo "$out"
cmd3="$build/bench/exact_offset_bench"
out3=$($cmd3 2>&1) || { echo "$out3"; exit 1; }
out3=$(echo "$out3" | grep -v "Library was built as DEBUG")
echo "$out3"
cmd4="$build/bench/csg_bench"
out4=$($cmd4 2>&1) || { echo "$out4"; exit 1; }
out4=$(echo "$out4" | grep -v "Library was built as DEBUG")
echo "$out4"
cmd5="$build/bench/arcfit_bench"
out5=$($cmd5 2>&1) || { echo "$out5"; exit 1; }
echo "$out5"
cmd6="$build/bench/mesh_sampler_bench"
out6=$($cmd6 2>&1) || { echo "$out6"; exit 1; }
echo "$out6"
cmd7="$build/bench/render_bench"
out7=$($cmd7 2>&1) || { echo "$out7"; exit 1; }
echo "$out7"
cmd8="$build/bench/xscan_bench"
out8=$($cmd8 2>&1) || { echo "$out8"; exit 1; }
echo "$out8"
cmd2="$build/bench/sweep_bench"
out2=$($cmd2 2>&1) || { echo "$out2"; exit 1; }
out2=$(echo "$out2" | grep -v "Library was built as DEBUG")
echo "$out2"
{
  echo "# Benchmark results"
  echo
  echo "Latest run, written by \`bench/run.sh\`. Baselines and variants run side by side in one process."
  echo
  echo "- date: $(date -u +%Y-%m-%dT%H:%MZ)"
  echo "- machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(free -g | awk '/Mem:/{print $2}') GiB"
  echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
  echo "- command: \`bench/run.sh\` (runs \`inverse_offset_bench --benchmark_repetitions=1\`, \`exact_offset_bench\`, \`csg_bench\`, \`arcfit_bench\`, \`mesh_sampler_bench\`, \`render_bench\` and \`sweep_bench\`)"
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
  echo
  echo "## Exact sweep (issue 6) against the sampled-positions baseline"
  echo
  echo "A zig-zag over the whole bunny (fitted to 100 mm) through exact drop-cutter CL points: 6 mm"
  echo "ball, rows 1 mm apart, CL every 0.5 mm (17 892 moves), box stock, verification pixels 0.05 mm"
  echo "(3.56 M px). \`BM_SweepExact\`: \`cam::Simulate\`, the lower envelope of the swept tool at every"
  echo "pixel centre with the per-move load figures; its updates are envelope evaluations (pixels the"
  echo "cheap bound cannot skip). \`BM_SweepSampledPositions/N\`: the tool stamped every N/4 x pitch along"
  echo "each move (step_mm), min over stamps, same bands and threads; its updates are stamp-pixel"
  echo "evaluations. err_*: how far the machined surface is above the exact one over the cut pixels"
  echo "(material the baseline forgets); gouge_err_mm: how much shallower its deepest gouge is."
  echo
  echo '```'
  echo "$out2"
  echo '```'
  echo
  echo "Reading it: the exact sweep has no sampling error by construction (0 against itself; held to an"
  echo "independent stamping at 0.005 mm in tests/cam/simulate_test.cpp: 1.8e-6 mm on every pixel no steeper"
  echo "than 45 degrees, the same deepest gouge to 1e-4 mm). The baseline's"
  echo "error falls with the square of its step near the tool's bottom but stays visible at the rim"
  echo "(err_max); at a step equal to the pixel pitch it leaves up to a few hundredths of a mm and takes"
  echo "about twice the exact sweep's time, and it needs a step of a quarter pitch and ~9x the time to"
  echo "get within 0.01 mm. Swept-pixel throughput compares as px/s (verification pixels per second)."
  echo
  echo "## Exact inverse offset (issue 3) against brute force and per-point drop-cutter"
  echo
  echo "\`BM_Fast/PART/TOOL/PITCH_UM\`: the exact triangle-major inverse offset (\`gbcam cl\`'s default);"
  echo "\`BM_BruteForce/...\`: depth buffer at the same pitch plus its dilation (the baseline), over the"
  echo "whole part's XY box. PART 0 = bunny (100 mm, 69 k triangles), 1 = gearwheel (60 mm); TOOL (6 mm):"
  echo "0 ball, 1 flat, 2 bull (1 mm corner), 3 vee 90°, 4 tapered ball (10°, 2 mm ball). err_* against"
  echo "the per-point oracle on ~4000 samples (f = 1e-15, m = 1e-3); oracle_px/s is the oracle's rate on"
  echo "one core. \`BM_RadiusPx/N/M\`: a 64 x 64 window on the bunny's back, ball, pitch 3/N mm (radius"
  echo "N pixels), M = 0 fast, 1 brute force. One iteration each, first-touch page faults included"
  echo "(~10 us per 4 KiB page on this VM)."
  echo
  echo '```'
  echo "$out3"
  echo '```'
  echo
  echo "Speed-up of the exact method over brute force at the same pitch (Time of BM_BruteForce /"
  echo "Time of BM_Fast, both columns given), and against the radius in pixels:"
  echo
  echo "$out3" | python3 bench/exact_offset_summary.py
  echo
  echo "Reading it: the fast method's error is rounding (below 1e-13 mm) for every cutter, where brute"
  echo "force errs by tens of mm at silhouettes; compare the two Time columns row by row for the speed-up"
  echo "at each pitch, and oracle_px/s against px/s for the per-point ratio. Against the radius in"
  echo "pixels brute force grows with its square and the fast method does not grow (it depends on the"
  echo "primitives within reach of the window, not on the footprint)."
  echo
  echo "## Exact move check (cam::MeshSampler) against checking a move by sampling the exact CL"
  echo
  echo "\`mesh_sampler_bench\`: bunny at 100 mm, 6 mm ball, 4000 moves from a random point of the part's"
  echo "box to one 0.1-2 mm away, both ends on the exact CL (as a path's samples are), one thread."
  echo "\`exact\` = \`MeshSampler::ChordGouge\` (per-triangle concavity of the drop along the move, golden"
  echo "section with a concave bound); \`sampled k\` = max of At − z at k + 1 evenly spaced positions (k = 1:"
  echo "the ends only). \"missed\": moves the exact check finds cutting deeper than 0.002 mm (the jobs'"
  echo "chord tolerance) that the row passes; \"below exact\": how much shallower it reports the cut."
  echo "Point rows: the pruned \`At\` against \`DropCutterOracle::At\`."
  echo
  echo "$out6"
  echo
  echo "Reading it: checking a move by sampling along it misses cuts at every density (at 64 samples, 3"
  echo "of 2158 cutting moves still pass, and depths are underreported by up to 0.9 mm where the tool's"
  echo "rim meets the ear walls); the exact check costs about what 4 samples do and misses none. It is"
  echo "what makes \`cl = \"exact\"\` job operations gouge-free on the mesh (samples/mould: the rest pass)."
  echo
  echo "## Parts from CSG (issue 4): the direct G-buffer against the CGAL path and OpenSCAD's STL export"
  echo
  echo "The three OpenSCAD models of \`samples/csg/\` (bracket, flange, housing: MODEL 0, 1, 2), exported"
  echo "to \`.csg\` by Debian's openscad 2021.01, at pitches 200 and 100 µm over the part's XY box."
  echo "\`BM_Direct\`: \`RenderCsg\`, the depth straight from the exact primitives. \`BM_Cgal\`:"
  echo "\`CsgToMesh\` (CGAL corefinement, exact constructions, OpenSCAD's fragment counts) then the mesh"
  echo "rasterizer. \`BM_OpenScadStl\`: \`openscad --export-format binstl\` as a process (CGAL Nef"
  echo "polyhedra), then read and rasterized. err_* is |depth − direct depth| over the pixels either hits"
  echo "(mm; that is the tessellation itself, largest at silhouettes of curved walls where a polygon's"
  echo "edge and the circle part); out_of_bound_px counts pixels where the mesh depth leaves the band"
  echo "between the direct depth of the solid offset by −δ and +δ (δ = CsgTessellationBound + 1e-4 mm):"
  echo "0 means the mesh is exactly what its \`\$fn\` allows. For BM_Direct, err_* is against a render"
  echo "with a 1e-12 regularization tolerance (what the default 1e-9·size tolerance moves)."
  echo
  echo '```'
  echo "$out4"
  echo '```'
  echo
  echo "Reading it: the direct G-buffer needs no boundary evaluation, so its time is the pixels times"
  echo "the primitives the bounds let through, and it is the exact solid (its err is the regularization,"
  echo "below 1e-7 mm); the mesh paths pay a boolean evaluation first (OpenSCAD's Nef polyhedra take"
  echo "seconds) and then differ from the exact solid by their tessellation, within the bound."
  echo
  echo "## Arc fitting against one-sided simplification (raster finish of the bunny)"
  echo
  echo "\`arcfit_bench\`: bunny at 100 mm, 6 mm ball, point-sampled depth buffer at 0.1 mm"
  echo "(DepthBufferSampler), passes along X every 0.5 mm, CL every 0.1 mm, chords certified to 0.002 mm,"
  echo "no simplification: that raw chain is row (a) and the reference of every deviation. Rows (b)-(h):"
  echo "\`SimplifyOneSided\` and/or \`FitArcs\` (XZ, one-sided) per pass at the tolerance named; (d), (g),"
  echo "(h) are FitArcs alone, which also merges straight spans by the same one-sided rule. Deviation:"
  echo "every output move sampled every 5 µm (arcs by \`cam::ArcPointsN\`) against the raw polyline at the"
  echo "same x; min dev < 0 would be an added gouge (−1.7e-12 is the measurement's rounding, the same for"
  echo "the raw chain against itself). G-code: one-way passes, linuxcnc dialect. fit ms: one thread, all passes."
  echo
  echo "$out5"
  echo
  echo "Reading it: lines alone barely shorten this chain (the CL of a point-sampled depth buffer is the"
  echo "upper envelope of 3 mm spherical caps, one per pixel, so it is curved nearly everywhere); arcs"
  echo "cut the moves ~3x at the same tolerance with no added gouge, the bytes less (an arc block is"
  echo "longer). Deviations add up when the two run one after the other ((e): up to 2 x tol)."
  echo
  echo "$out7"
  echo
  echo "Reading it: the exact mode has no sampling error (its row is the reference's own noise); Monte"
  echo "Carlo's falls as N^-1/2 to N^-3/4 and costs N shadow rays a point, so the exact pass, at the"
  echo "cost of a few dozen light samples, is below the error of 256 (acceptance of issue 21). The"
  echo "buffer hands the clipper only the polygons whose shadow volume may reach the point: hundreds"
  echo "to thousands of times fewer candidates than the polygon count, and the exact result unchanged."
  echo
  echo "## Cross scan buffer (issue 22): exact anti-aliasing against 16/64/256-sample supersampling"
  echo
  echo "\`build/bench/xscan_bench\`: constant materials, no light; error per pixel against exact polygon"
  echo "booleans (Clipper 1, the tests' reference); the whole render timed, three alternated runs, the fastest kept."
  echo
  echo '```'
  echo "$out8"
  echo '```'
} > bench/RESULTS.md
