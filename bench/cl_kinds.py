#!/usr/bin/env python3
"""Speed against error of the whole job for each CL kind (issue 18, item 4).

Runs `gbcam mill` with default options on the Stanford bunny (--up y --fit 100, ball:6, step-over
0.5, pitch 0.1: roughing then a raster finish) and on the bracket CSG part (samples/bracket/
bracket.toml, ball:2, step-over 0.2, pitch 0.1) once per CL kind (exact, certified, sampled), one
after the other in one run, and prints a markdown table per part: wall time per stage (from
report.json's timings_s), the finish's leftover p95 and max gouge on the verification grid, the
CL against exact drop-cutter at the report's 400 random points (mesh parts), and the verdict.

  bench/cl_kinds.py [BUILD_DIR [PART ...]]   (default build/, both parts; PART: bunny, bracket)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "build")
gbcam = os.path.join(build, "app", "gbcam")
bunny = os.path.join(build, "_deps", "stl-models", "objects", "bunny.bin.stl")

parts = [
    ("bunny (69 k triangles, 100 mm)", [bunny, "--up", "y", "--fit", "100", "--tool", "ball:6", "--stepover", "0.5", "--pitch", "0.1"]),
    ("bracket (CSG, 70 x 40 x 12 mm)", [os.path.join(root, "samples", "bracket", "bracket.toml"), "--tool", "ball:2",
                                        "--stepover", "0.2", "--pitch", "0.1"]),
]
if len(sys.argv) > 2:
    parts = [p for p in parts if p[0].split()[0] in sys.argv[2:]]
kinds = ["exact", "certified", "sampled"]
stages = ["gbuffer", "cl_map", "toolpath", "link", "post", "verify", "oracle"]

print("## Speed against error of the whole job per CL kind (issue 18)")
print()
print("`bench/cl_kinds.py`: `gbcam mill PART` with default options (roughing, then a raster finish) per")
print("`--cl` kind, one after the other in one run. Stage times are wall seconds on all cores from")
print("report.json (`timings_s`, summed over the operations); leftover and gouge are the finish's, on")
print("the verification grid; CL vs exact: the last operation's CL model against exact drop-cutter on")
print("the part's mesh at 400 random points (above max / below max, mm).")
print()
for name, args in parts:
    print(f"### {name}: `gbcam mill {' '.join(os.path.relpath(a, root) if os.path.isabs(a) else a for a in args)} --cl KIND`")
    print()
    print("| cl | " + " | ".join(stages) + " | wall s | leftover p95 mm | max gouge mm | CL above / below exact mm | verdict |")
    print("| --- |" + " ---: |" * (len(stages) + 4) + " --- |")
    for kind in kinds:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.monotonic()
            p = subprocess.run([gbcam, "mill", *args, "--cl", kind, "--out", out], capture_output=True, text=True)
            wall = time.monotonic() - t0
            if p.returncode not in (0, 3):
                print(p.stderr, file=sys.stderr)
                sys.exit(f"gbcam mill --cl {kind} failed ({p.returncode})")
            r = json.load(open(os.path.join(out, "report.json")))
        t = r.get("timings_s", {})
        fin = r["operations"][-1]["verification"]
        acc = r.get("accuracy", {}).get("cl_vs_exact_drop_cutter", {})
        clcol = f"{acc.get('above_max_mm', 0):.4f} / {acc.get('below_max_mm', 0):.4f}" if acc.get("samples", 0) else "(no mesh)"
        verdict = "passed" if r["total"]["passed"] else "FAILED: " + "; ".join(fin.get("why", []))[:80]
        cells = [f"{t.get(s, 0):.2f}" for s in stages]
        print(f"| {kind} | " + " | ".join(cells) + f" | {wall:.1f} | {fin['p95_leftover_mm']:.4f} | {fin['max_gouge_mm']:.4f} | {clcol} | {verdict} |")
        sys.stdout.flush()
    print()
