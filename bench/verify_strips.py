#!/usr/bin/env python3
"""Verification in strips under a memory budget (issue 19, item 5): one piece against strips.

`gbcam mill` on the bunny (roughing, then a raster finish) gives the finish's program and the
roughed stock (the roughing program's own verification in the job, saved as its stock.exr at
--verify-pitch); then `gbcam verify` runs the finish on that stock twice: in one piece (the
default budget) and under --mem-limit (strips of rows). Checks, before any time is printed: the
budget really split the grid (more than one strip) and the one-piece run did not; every figure of
the two report.json files is the same value (a walk over both, all but the command, the timings,
the output paths and the memory block); loads.csv, load.svg, machined.png and deviation.png are
byte-identical; `idiff` with no tolerance passes on stock.exr and deviation.exr. Prints a table:
strips, wall time, peak RSS (wait4's rusage), and the report's gouge, leftover and removed volume.

  bench/verify_strips.py [--stepover MM] [--pitch MM] [--verify-pitch MM] [--mem-limit SIZE]
  (GBCAM_BUILD_DIR: the build folder, default build/)
"""
import argparse
import filecmp
import json
import os
import tempfile

import benchlib as bl

ap = argparse.ArgumentParser()
ap.add_argument("--stepover", default="1")
ap.add_argument("--pitch", default="0.2")
ap.add_argument("--verify-pitch", default="0.1")
ap.add_argument("--mem-limit", default="128M")
a = ap.parse_args()

# Figures that may differ between the two runs: how they ran, not what they found.
kHowItRan = {"command", "timings_s", "outputs", "memory"}


def Walk(x, y, path, diffs):
    if isinstance(x, dict) and isinstance(y, dict):
        for k in sorted(set(x) | set(y)):
            if not path and k in kHowItRan:
                continue
            if k not in x or k not in y:
                diffs.append(f"{path}/{k}: only in one report")
            else:
                Walk(x[k], y[k], f"{path}/{k}", diffs)
    elif isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y):
            diffs.append(f"{path}: {len(x)} against {len(y)} entries")
        for k, (u, v) in enumerate(zip(x, y)):
            Walk(u, v, f"{path}[{k}]", diffs)
    elif x != y:  # the same double: JSON writes each with its shortest round-trip digits
        diffs.append(f"{path}: {x!r} against {y!r}")


def Count(x):
    """Numbers in a report (the figures the walk compared)."""
    if isinstance(x, dict):
        return sum(Count(v) for v in x.values())
    if isinstance(x, list):
        return sum(Count(v) for v in x)
    return 1 if isinstance(x, (int, float)) and not isinstance(x, bool) else 0


with tempfile.TemporaryDirectory(prefix="gbcam-verify-strips-") as tmp:
    mill_args = ["mill", *bl.BUNNY_ARGS, "--tool", "ball:6", "--stepover", a.stepover, "--pitch", a.pitch,
                 "--verify-pitch", a.verify_pitch]
    load0 = bl.Load()
    # gbcam runs in tmp, so the report's paths are relative to it.
    mill = bl.Run([bl.GBCAM, *mill_args, "--out", "m"], ok_codes=(0, 3), cwd=tmp)
    job = json.load(open(os.path.join(tmp, "m", "report.json")))
    rough, finish = job["operations"][0], job["operations"][-1]
    stock, program, tool = rough["verification"]["stock_exr"], finish["program"], finish["tool"]["spec"]
    for p in (stock, program):
        if not os.path.exists(os.path.join(tmp, p)):
            bl.Fail(f"the mill's report names {p}, which is not there")
    verify_args = ["verify", program, "--part", *bl.BUNNY_ARGS, "--stock", stock, "--tool", tool]
    runs = {}
    for name, extra in (("one", []), ("strips", ["--mem-limit", a.mem_limit])):
        out = os.path.join(tmp, name)
        r = bl.Run([bl.GBCAM, *verify_args, *extra, "--out", name], ok_codes=(0, 3), cwd=tmp)
        runs[name] = (r, json.load(open(os.path.join(out, "report.json"))), out)
    load1 = bl.Load()

    (r1, j1, o1), (r2, j2, o2) = runs["one"], runs["strips"]
    m1, m2 = j1["memory"], j2["memory"]
    if m1["strips"] != 1:
        bl.Fail(f"the default budget already split the grid ({m1['strips']} strips)")
    if m2["strips"] < 2:
        bl.Fail(f"--mem-limit {a.mem_limit} left the grid in one piece: choose a smaller budget or a finer --verify-pitch")
    diffs = []
    Walk(j1, j2, "", diffs)
    if diffs:
        bl.Fail("report.json differs between one piece and strips:\n  " + "\n  ".join(diffs[:20]))
    compared = Count({k: v for k, v in j1.items() if k not in kHowItRan})
    sections = [k for k, v in j1.items() if k not in kHowItRan and Count(v) > 0]
    same_files = ["loads.csv", "load.svg", "machined.png", "deviation.png"]
    for n in same_files:
        if not filecmp.cmp(os.path.join(o1, n), os.path.join(o2, n), shallow=False):
            bl.Fail(f"{n} differs between one piece and strips")
    exrs = ["stock.exr", "deviation.exr"]
    for n in exrs:
        if not bl.Idiff(os.path.join(o1, n), os.path.join(o2, n)):
            bl.Fail(f"idiff: {n} differs between one piece and strips")

g = j1["stock"]["grid"]
dev = j1["deviation"]
part_shown = " ".join(bl.Rel(x) for x in bl.BUNNY_ARGS)
print("## Verification in strips under a memory budget (issue 19, item 5)")
print()
print(f"`bench/verify_strips.py --stepover {a.stepover} --pitch {a.pitch} --verify-pitch {a.verify_pitch} "
      f"--mem-limit {a.mem_limit}`: the job")
print(f"`gbcam {' '.join(bl.Rel(x) for x in mill_args)}` (z-level roughing, then a raster finish;")
print(f"{mill.wall_s:.1f} s wall) gives the finish's program ({finish['moves']} moves) and the roughed stock: the roughing")
print(f"program's own verification in that job, saved at {a.verify_pitch} mm. The finish is verified on it,")
print(f"{g['nx']} x {g['ny']} px at {g['pitch_mm']} mm: `gbcam verify 02-finish.ngc --part {part_shown} --stock 01-rough-stock.exr")
print(f"--tool {tool} [--mem-limit {a.mem_limit}]`. Each run once, one after the other (load average {load0} before,")
print(f"{load1} after); wall time and peak RSS (the process's maxrss from wait4, what `/usr/bin/time -v` reports).")
print()
print("| run | strips | wall s | peak RSS | estimated held | max gouge | leftover max / p95 | removed |")
print("| --- | --- | ---: | ---: | ---: | --- | --- | ---: |")
for label, r, j in (("one piece (default budget, a quarter of memory)", r1, j1), (f"`--mem-limit {a.mem_limit}`", r2, j2)):
    m, d = j["memory"], j["deviation"]
    how = "1" if m["strips"] == 1 else f"{m['strips']} x {m['strip_rows']} rows, halo {m['halo_rows']}"
    at = d["max_gouge_at"]
    print(f"| {label} | {how} | {r.wall_s:.1f} | {bl.Kb(r.peak_rss_kb)} | {m['estimated_bytes'] / 2**20:.0f} MiB | "
          f"{d['max_gouge_mm']:.4f} mm at ({at[0]:.3f}, {at[1]:.3f}) | {d['max_leftover_mm']:.4f} / "
          f"{d['p95_leftover_mm']:.4f} mm | {j['removed_volume_mm3']:.1f} mm³ |")
print()
print(f"Checked before this table was printed: every figure of report.json but the command, the timings, the")
print(f"outputs and the memory block is the same value (a JSON walk over both reports: {compared} numbers, 0")
print(f"differences, in {', '.join(f'`{k}`' for k in sections)});")
print(f"{', '.join(same_files)} are byte-identical; `idiff -fail 0 -failpercent 0 -warn 0` passes on")
print(f"{' and '.join(exrs)}. In strips the peak RSS is {r2.peak_rss_kb / r1.peak_rss_kb:.2f}x the one-piece run's at "
      f"{r2.wall_s / r1.wall_s:.2f}x its wall time: the strips cost the halo rows' simulation "
      f"({m2['halo_rows']} of {m2['strip_rows']} rows on each side), and what is held whatever the grid (the part, the")
print("program and its plan, the exact 95th percentiles of the whole grid) bounds the saving at this size; the")
print("grids themselves are what the strips bound, so the saving grows with the grid.")
