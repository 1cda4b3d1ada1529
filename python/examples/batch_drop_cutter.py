#!/usr/bin/env python3
"""OpenCAMLib's BatchDropCutter example, done with gbcam.

The OpenCAMLib script this reproduces (ocl 2023, examples/python/batchdropcutter_test.py style):

    s = ocl.STLSurf()
    ocl.STLReader("part.stl", s)
    cutter = ocl.BallCutter(4.0, 20.0)          # diameter, length
    bdc = ocl.BatchDropCutter()
    bdc.setSTL(s)
    bdc.setCutter(cutter)
    for x in xs:
        for y in ys:
            bdc.appendPoint(ocl.CLPoint(x, y, zmin))  # drop from above onto z >= zmin
    bdc.run()
    for p in bdc.getCLPoints():
        print(p.x, p.y, p.z)

With gbcam the grid of points is a gbcam.Grid and drop-cutter is the exact inverse offset over it:
the CL map `gbcam cl` computes, every sample equal to exact drop-cutter against every triangle.

    python3 batch_drop_cutter.py part.stl --diameter 4 --step 0.5 --out cl.txt
"""
import argparse
import math
import sys
import time

import numpy as np

import gbcam


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("stl", help="the part (STL/OBJ/OFF/PLY; .csg/.toml CSG works too)")
    ap.add_argument("--diameter", type=float, default=4.0, help="ball diameter, mm")
    ap.add_argument("--step", type=float, default=0.5, help="spacing of the points, mm")
    ap.add_argument("--up", default="z", help="z, or y for a Y-up file")
    ap.add_argument("--out", help="write the CL points here, one 'x y z' line each")
    a = ap.parse_args(argv)

    part = gbcam.load_part(a.stl, up=a.up)
    lo, hi = part.bounds["min"], part.bounds["max"]
    # The points: a grid from the part's lower XY corner at `step`, covering its box.
    nx = int(math.floor((hi[0] - lo[0]) / a.step)) + 1
    ny = int(math.floor((hi[1] - lo[1]) / a.step)) + 1
    grid = gbcam.Grid.from_sample_origin(lo[0], lo[1], a.step, nx, ny)

    t0 = time.perf_counter()
    cl = gbcam.cl_map(part, f"ball:{a.diameter:g}", grid, floor=lo[2])  # zmin: the part's bottom
    seconds = time.perf_counter() - t0

    x, y = np.meshgrid(grid.xs(), grid.ys())
    points = np.column_stack([x.ravel(), y.ravel(), cl.z.ravel()])
    print(f"{len(points)} CL points ({nx} x {ny}) for {cl.tool} on {part.triangles} triangles "
          f"in {seconds:.3f} s; tip z {points[:, 2].min():.4f} .. {points[:, 2].max():.4f} mm")
    for p in points[:: max(1, len(points) // 5)]:
        print(f"  CLPoint({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f})")
    if a.out:
        np.savetxt(a.out, points, fmt="%.6f")
        print(f"-> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
