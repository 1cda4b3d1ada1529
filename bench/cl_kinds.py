#!/usr/bin/env python3
"""Speed against error of the whole job for each CL kind (issue 18, item 4).

Runs `gbcam mill` with default options on the Stanford bunny (--up y --fit 50 by default, ball:6:
roughing then a raster finish) and on the bracket CSG part (samples/bracket/bracket.toml, ball:2) once per
CL kind (exact, certified, sampled), one after the other in one run, and prints a markdown table
per part: wall time per stage (from report.json's timings_s), the finish's leftover p95 and max
gouge on the verification grid, the CL against exact drop-cutter at the report's 400 random points
(mesh parts), and the verdict.

Checks, before a part's table is printed (each kind's contract against the exact drop-cutter the
report samples, and the verdict the job must reach): exact within its rounding bound above and
below; certified never below exact; sampled never above exact
(point samples only miss contacts); every operation of the exact and certified jobs verified
without a gouge or collision (the job's own verdict, which also holds its through holes and flats,
is a column of the table).

  bench/cl_kinds.py [--bunny-fit MM] [--bunny-stepover MM] [--bunny-pitch MM] [--bracket-stepover MM]
                    [--bracket-pitch MM] [PART ...]   (PART: bunny, bracket; default both)
  (GBCAM_BUILD_DIR: the build folder, default build/; the first positional argument may also be
  the build folder, as before)
"""
import argparse
import json
import os
import sys
import tempfile

if len(sys.argv) > 1 and os.path.isdir(sys.argv[1]):  # the old form: cl_kinds.py BUILD_DIR [PART ...]
    os.environ["GBCAM_BUILD_DIR"] = os.path.abspath(sys.argv.pop(1))
import benchlib as bl  # noqa: E402 (reads GBCAM_BUILD_DIR)

ap = argparse.ArgumentParser()
# The bunny at the size (fitted to 100 mm, step-over 0.5, pitch 0.1) takes ~8 min for
# certified and more for sampled on a 2-core machine, nearly all of it the certified model's links
# of the roughing (a coarser pitch and step-over barely change that): bench/run.sh uses a smaller
# fit, with an eighth of the roughing's moves, at which all three finish.
ap.add_argument("--bunny-fit", default="50")
ap.add_argument("--bunny-stepover", default="0.5")
ap.add_argument("--bunny-pitch", default="0.1")
ap.add_argument("--bracket-stepover", default="0.2")
ap.add_argument("--bracket-pitch", default="0.1")
ap.add_argument("parts", nargs="*", metavar="PART", help="bunny, bracket (default: both)")
a = ap.parse_args()
for p in a.parts:
    if p not in ("bunny", "bracket"):
        ap.error(f"unknown part '{p}' (bunny, bracket)")

kRoundingMm = 1e-6  # the exact CL's rounding bound is 1e-8 mm (gbcam cl prints it); 100x margin
parts = [
    ("bunny", f"bunny (69 k triangles, {a.bunny_fit} mm)",
     [bl.BUNNY, "--up", "y", "--fit", a.bunny_fit, "--tool", "ball:6", "--stepover", a.bunny_stepover, "--pitch", a.bunny_pitch]),
    ("bracket", "bracket (CSG, 70 x 40 x 12 mm)",
     [os.path.join(bl.ROOT, "samples", "bracket", "bracket.toml"), "--tool", "ball:2", "--stepover", a.bracket_stepover,
      "--pitch", a.bracket_pitch]),
]
if a.parts:
    parts = [p for p in parts if p[0] in a.parts]
kinds = ["exact", "certified", "sampled"]
stages = ["gbuffer", "cl_map", "toolpath", "link", "post", "verify", "oracle"]

sections = []
load0 = bl.Load()
for key, name, args in parts:
    rows = []
    for kind in kinds:
        with tempfile.TemporaryDirectory(prefix="gbcam-cl-kinds-") as out:
            # 3: the job ran and its verdict failed (a gouge): a figure of the table, not an error.
            r = bl.Run([bl.GBCAM, "mill", *args, "--cl", kind, "--out", out], ok_codes=(0, 3))
            rep = json.load(open(os.path.join(out, "report.json")))
        t = rep.get("timings_s", {})
        fin = rep["operations"][-1]["verification"]
        acc = rep.get("accuracy", {}).get("cl_vs_exact_drop_cutter", {})
        passed = rep["total"]["passed"]
        # The job's verdict also holds its holes and flats to the part (a ball raster leaves a
        # through hole's floor): the kinds' contract is on what each operation cut.
        ops_passed = all(o["verification"]["passed"] for o in rep["operations"])
        job_why = rep.get("verification", {}).get("job", {}).get("why", [])
        mesh = acc.get("samples", 0) > 0
        above, below = acc.get("above_max_mm", 0), acc.get("below_max_mm", 0)
        # Each kind's contract, against the report's exact drop-cutter samples.
        if mesh and kind == "exact" and (above > kRoundingMm or below > kRoundingMm):
            bl.Fail(f"{key}: exact CL off exact drop-cutter by {above} above / {below} below mm")
        if mesh and kind == "certified" and below > kRoundingMm:
            bl.Fail(f"{key}: certified CL below exact drop-cutter by {below} mm")
        if mesh and kind == "sampled" and above > kRoundingMm:
            bl.Fail(f"{key}: sampled CL above exact drop-cutter by {above} mm")
        if kind in ("exact", "certified") and not ops_passed:
            bl.Fail(f"{key}: an operation of the {kind} job gouged or collided: {'; '.join(fin.get('why', []))}")
        clcol = f"{above:.4f} / {below:.4f}" if mesh else "(no mesh)"
        why = fin.get("why", []) + job_why
        verdict = "passed" if passed else f"FAILED ({len(why)}): " + why[0][:90] if why else "FAILED"
        cells = [f"{t.get(s, 0):.2f}" for s in stages]
        rows.append((kind, cells, r.wall_s, fin, clcol, verdict, rep))
    sections.append((key, name, args, rows))
load1 = bl.Load()

print("## Speed against error of the whole job per CL kind (issue 18)")
print()
print("`bench/cl_kinds.py`: `gbcam mill PART` with default options (z-level roughing, then a raster finish) per")
print("`--cl` kind, one after the other in one run (load average " + load0 + " before, " + load1 + " after).")
print("Stage times are wall seconds on all cores from report.json (`timings_s`, summed over the operations);")
print("leftover and gouge are the finish's, on the verification grid; CL vs exact: the last operation's CL model")
print("against exact drop-cutter on the part's mesh at the report's random points (above max / below max, mm).")
print("Checked before a table is printed: exact CL within " + f"{kRoundingMm:g}" + " mm of exact drop-cutter, certified")
print("never below it, sampled never above it, and every operation of the exact and certified jobs verified without")
print("a gouge or collision. The verdict is the job's: its operations, and its holes cut through and flats within")
print("tolerance (the number of reasons, then the first).")
for key, name, args, rows in sections:
    print()
    print(f"### {name}: `gbcam mill {' '.join(bl.Rel(x) for x in args)} --cl KIND`")
    print()
    print("| cl | " + " | ".join(stages) + " | wall s | leftover p95 mm | max gouge mm | CL above / below exact mm | verdict |")
    print("| --- |" + " ---: |" * (len(stages) + 4) + " --- |")
    for kind, cells, wall, fin, clcol, verdict, rep in rows:
        print(f"| {kind} | " + " | ".join(cells) + f" | {wall:.1f} | {fin['p95_leftover_mm']:.4f} | {fin['max_gouge_mm']:.4f} | {clcol} | {verdict} |")
    ex = {k: (w, f) for k, _, w, f, _, _, _ in rows}
    print()
    print(f"The job per kind against exact: certified takes {ex['certified'][0] / ex['exact'][0]:.2f}x the wall time and leaves "
          f"p95 {ex['certified'][1]['p95_leftover_mm']:.4f} mm against {ex['exact'][1]['p95_leftover_mm']:.4f}; sampled takes "
          f"{ex['sampled'][0] / ex['exact'][0]:.2f}x, its deepest gouge {max(0.0, -ex['sampled'][1]['max_gouge_mm']):.4f} mm "
          f"(exact: {max(0.0, -ex['exact'][1]['max_gouge_mm']):.4f} mm; the gouge tolerance "
          f"{ex['exact'][1].get('gouge_tolerance_mm', 0):g} mm).")
