#!/usr/bin/env python3
"""CL map in tiles under a memory budget (issue 19, item 5): one piece against strips and tile jobs.

Runs `gbcam cl` on the bunny at a pitch whose map exceeds the budget: once in one piece (no
limit), once under --mem-limit (the map computed in strips and streamed to the EXR), as NX x NY
tile jobs one after the other and `gbcam cl-merge` of them. Checks, before any time is printed:
the checksum (jobs::MapChecksum, an order-free sum over samples, printed by gbcam) of the strips'
run and the sum of the tiles' checksums equal the one-piece map's; the strips really happened
(more than one); `idiff` with no tolerance passes on one-piece against strips and against the
merge. Prints a table: wall time, the compute time gbcam prints, peak RSS (wait4's rusage).

  bench/cl_tiles.py [--pitch MM] [--mem-limit SIZE] [--tiles NX,NY]
  (GBCAM_BUILD_DIR: the build folder, default build/)
"""
import argparse
import os
import re
import tempfile

import benchlib as bl

ap = argparse.ArgumentParser()
ap.add_argument("--pitch", default="0.02")
ap.add_argument("--mem-limit", default="128M")
ap.add_argument("--tiles", default="4,4")
a = ap.parse_args()
nx, ny = (int(v) for v in a.tiles.split(","))

base = ["cl", *bl.BUNNY_ARGS, "--tool", "ball:6", "--pitch", a.pitch]
shown = " ".join(bl.Rel(x) for x in base)
line_re = re.compile(r"^cl (\S+) (\d+) x (\d+) samples at [^\n]* in ([0-9.]+) s[;( ]", re.M)
sum_re = re.compile(r"checksum ([0-9a-f]{16})")
tiles_re = re.compile(r"(\d+) x (\d+) tiles under (\d+) MiB, halo ([0-9.]+) mm")


def Parse(r, what):
    m, c = line_re.search(r.out), sum_re.search(r.out)
    if not m or not c:
        bl.Fail(f"{what}: no 'cl ...' line or no checksum in gbcam's output:\n{r.out}")
    return {"tool": m.group(1), "nx": int(m.group(2)), "ny": int(m.group(3)), "s": float(m.group(4)),
            "sum": int(c.group(1), 16)}


with tempfile.TemporaryDirectory(prefix="gbcam-cl-tiles-") as tmp:
    f = lambda n: os.path.join(tmp, n)
    load0 = bl.Load()
    one = bl.Run([bl.GBCAM, *base, "--out", f("one.exr")])
    p1 = Parse(one, "one piece")
    strips = bl.Run([bl.GBCAM, *base, "--mem-limit", a.mem_limit, "--out", f("tiled.exr")])
    ps = Parse(strips, "--mem-limit")
    m = tiles_re.search(strips.out)
    if not m:
        bl.Fail(f"--mem-limit {a.mem_limit}: the map was not split (no 'tiles under' in the output):\n{strips.out}")
    sx, sy, budget_mib, halo_mm = int(m.group(1)), int(m.group(2)), int(m.group(3)), m.group(4)
    if sx * sy < 2:
        bl.Fail(f"--mem-limit {a.mem_limit} left the map in one piece: choose a finer --pitch or a smaller budget")
    jobs, tile_files = [], []
    for j in range(ny):
        for i in range(nx):
            out = f(f"tile_{i}_{j}.exr")
            jobs.append(bl.Run([bl.GBCAM, *base, "--tile", f"{i},{j}", "--tiles", a.tiles, "--out", out]))
            tile_files.append(out)
    pt = [Parse(r, "tile job") for r in jobs]
    merge = bl.Run([bl.GBCAM, "cl-merge", *tile_files, "--out", f("merged.exr")])
    load1 = bl.Load()

    # Agreement before any figure is printed.
    tile_sum = sum(p["sum"] for p in pt) % (1 << 64)
    if ps["sum"] != p1["sum"]:
        bl.Fail(f"the strips' checksum {ps['sum']:016x} differs from the one-piece map's {p1['sum']:016x}")
    if tile_sum != p1["sum"]:
        bl.Fail(f"the tiles' checksums sum to {tile_sum:016x}, the one-piece map's is {p1['sum']:016x}")
    if not bl.Idiff(f("one.exr"), f("tiled.exr")):
        bl.Fail("idiff: the strips' EXR differs from the one-piece EXR")
    if not bl.Idiff(f("one.exr"), f("merged.exr")):
        bl.Fail("idiff: the merged tiles' EXR differs from the one-piece EXR")
    one_mb = os.path.getsize(f("one.exr")) / 1e6

samples = p1["nx"] * p1["ny"]
print("## CL map in tiles under a memory budget (issue 19, item 5)")
print()
print(f"`bench/cl_tiles.py --pitch {a.pitch} --mem-limit {a.mem_limit} --tiles {a.tiles}`: the npm stl-models bunny,")
print(f"`--up y --fit 100`, tool `{p1['tool']}` (halo {halo_mm} mm), pitch {a.pitch} mm: {p1['nx']} x {p1['ny']}")
print(f"samples ({samples / 1e6:.1f} M; the one-piece EXR {one_mb:.0f} MB). Each run once, one after the other (load")
print(f"average {load0} before, {load1} after); wall time and peak RSS (the process's maxrss from")
print("wait4, what `/usr/bin/time -v` reports) measured around the process; \"CL\" is the time gbcam prints (the map,")
print("and for strips and tiles the EXR writes too); the rest of the wall time is loading the part and, in")
print("one piece, writing the EXR.")
print()
print("| run | command | pieces | wall s | CL s (printed) | peak RSS | checksum |")
print("| --- | --- | --- | ---: | ---: | ---: | --- |")
print(f"| one piece, no limit | `gbcam {shown} --out one.exr` | 1 | {one.wall_s:.2f} | {p1['s']:.2f} | "
      f"{bl.Kb(one.peak_rss_kb)} | {p1['sum']:016x} |")
print(f"| under `--mem-limit {a.mem_limit}` | same, `--mem-limit {a.mem_limit} --out tiled.exr` | {sx} x {sy} strips "
      f"({budget_mib} MiB) | {strips.wall_s:.2f} | {ps['s']:.2f} | {bl.Kb(strips.peak_rss_kb)} | {ps['sum']:016x} |")
print(f"| {nx} x {ny} tile jobs, one after another | same, `--tile I,J --tiles {a.tiles} --out tile_I_J.exr` "
      f"({nx * ny} processes) | {nx * ny} | {sum(r.wall_s for r in jobs):.2f} in all | "
      f"{min(p['s'] for p in pt):.2f}–{max(p['s'] for p in pt):.2f} each | "
      f"{bl.Kb(max(r.peak_rss_kb for r in jobs))} (largest job) | sum of the {nx * ny}: {tile_sum:016x} |")
print(f"| merge | `gbcam cl-merge tile_*.exr --out merged.exr` | — | {merge.wall_s:.2f} | — | "
      f"{bl.Kb(merge.peak_rss_kb)} | — |")
print()
print("Checked before this table was printed: the checksums above are equal (`jobs::MapChecksum`: an order-free")
print("sum over samples of a 64-bit mix of each double's bits and its grid index, so equal checksums mean the")
print("same doubles at the same samples, but for a 2^-64 chance), and `idiff -fail 0 -failpercent 0 -warn 0`")
print("passes on one.exr against tiled.exr and against merged.exr (every pixel of every channel equal).")
print(f"Under the budget the peak RSS is {strips.peak_rss_kb / one.peak_rss_kb:.2f}x the one-piece run's at "
      f"{strips.wall_s / one.wall_s:.2f}x its wall time; the largest tile job holds "
      f"{max(r.peak_rss_kb for r in jobs) / one.peak_rss_kb:.2f}x, and the {nx * ny} jobs with the merge take "
      f"{(sum(r.wall_s for r in jobs) + merge.wall_s) / one.wall_s:.2f}x the one-piece wall time (each job loads the "
      "part again; the merge reads and writes every sample).")
