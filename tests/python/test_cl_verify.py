"""CL maps (every cutter kind) against closed forms, the bunny against `gbcam cl` bit for bit, and
verification of a program against the swept volume it must leave."""
import math
import re
import subprocess
import sys

import numpy as np
import pytest

import gbcam

# One row at y = 15 across the box's top edge x = 40 (15 mm from the y walls, beyond every
# tool's radius), sample centres off the edge.
EDGE_GRID = gbcam.Grid.from_sample_origin(30.05, 15.0, 0.1, 170, 1)


def _edge_closed_form(spec, d):
    """Tip z of a tool over the box's edge (top z = 10, floor z = 0) at horizontal offset d past it."""
    R = 3.0
    if d <= 0:
        return 10.0
    if d >= R:
        return 0.0
    if spec == "flat:6":
        return 10.0  # the flat bottom still rests on the edge
    if spec == "ball:6":
        return 10.0 - R + math.sqrt(R * R - d * d)
    if spec == "bull:6:1":  # torus: corner radius r about the ring of radius R - r
        r = 1.0
        return 10.0 if d <= R - r else 10.0 - r + math.sqrt(r * r - (d - (R - r)) ** 2)
    if spec == "vee:6:90":  # a 90-degree cone: the edge meets its side at height d above the tip
        return 10.0 - d
    raise AssertionError(spec)


@pytest.mark.parametrize("spec", ["flat:6", "ball:6", "bull:6:1", "vee:6:90"])
def test_cl_over_box_edge_matches_closed_form(box_part, spec):
    cl = gbcam.cl_map(box_part, spec, EDGE_GRID, floor=0.0)
    assert cl.kind == "exact" and cl.z.shape == (1, 170)
    want = np.array([_edge_closed_form(spec, x - 40.0) for x in EDGE_GRID.xs()])
    # The exact inverse offset evaluates these contacts in double: rounding only (~1e-14 mm);
    # 1e-9 mm still catches any modelling error.
    np.testing.assert_allclose(cl.z[0], want, rtol=0, atol=1e-9)


def test_cl_of_a_csg_sphere_is_the_grown_sphere():
    # A ball of radius R over a sphere of radius r: the tip at horizontal distance rho from the
    # centre stands at sqrt((r + R)^2 - rho^2) - R while the contact is on the sphere. The exact
    # CL of a CSG part runs on its CGAL mesh with the tool held its tessellation bound delta off
    # it: never below the part's true CL, at most 2 delta above (ARCHITECTURE.md, "One CL model").
    part = gbcam.csg_part("[part]\ncsg = { sphere = 10 }\n", name="sphere.toml")
    cl = gbcam.cl_map(part, "ball:6", pitch=1.0)
    delta = cl.mesh_delta_mm
    assert 0 < delta < 0.05 and cl.mesh_triangles > 1000
    rho2 = cl.grid.xs()[None, :] ** 2 + cl.grid.ys()[:, None] ** 2
    on_sphere = rho2 < 99  # contact on the upper hemisphere needs rho < r + R = 13; keep clear of it
    want = np.sqrt(169 - rho2[on_sphere]) - 3
    got = cl.z[on_sphere]
    assert np.all(got >= want - 1e-9) and np.all(got <= want + 2 * delta + 1e-9)
    assert (got - want).max() > 0.1 * delta  # the tessellation's margin is really there


def test_cl_kinds_and_interval(box_part):
    grid = gbcam.Grid.from_sample_origin(30.05, 15.0, 0.1, 170, 1)
    exact = gbcam.cl_map(box_part, "ball:6", grid, floor=0.0)
    cert = gbcam.cl_map(box_part, "ball:6", grid, floor=0.0, kind="certified", interval=True)
    assert cert.kind == "certified"
    # The certified model is never below exact drop-cutter (its guarantee) and does lie above it
    # somewhere past the edge (the tool widened by the cell's half diagonal); its interval holds
    # exact drop-cutter: the point samples' CL (never above) to the certified one (never below).
    # 1e-12 mm: rounding of values near 10 mm.
    assert np.all(cert.z >= exact.z - 1e-12)
    assert (cert.z - exact.z).max() > 1e-3
    assert np.all(cert.lo <= exact.z + 1e-12) and np.all(cert.hi >= exact.z - 1e-12)
    with pytest.raises(gbcam.Error, match="kind"):
        gbcam.cl_map(box_part, "ball:6", grid, kind="fast")
    with pytest.raises(gbcam.Error):
        gbcam.cl_map(box_part, "sphere:6", grid)
    assert gbcam.tool_spec("bull:10:1,flutes=4").startswith("bull:10:1")


def _splitmix_checksum(z):
    """gbcam cl's map checksum, computed here from the array's own bits (independent code):
    sum over samples k of mix(bits(z_k) ^ mix(k + golden)), splitmix64's finalizer, mod 2^64."""
    mask = (1 << 64) - 1

    def mix(v):
        v = ((v ^ (v >> 30)) * 0xBF58476D1CE4E5B9) & mask
        v = ((v ^ (v >> 27)) * 0x94D049BB133111EB) & mask
        return v ^ (v >> 31)

    bits = np.ascontiguousarray(z, dtype=np.float64).view(np.uint64).ravel()
    total = 0
    for k, b in enumerate(bits.tolist()):
        total = (total + mix(b ^ mix((k + 0x9E3779B97F4A7C15) & mask))) & mask
    return total


def test_bunny_cl_equals_gbcam_cl_bit_for_bit(gbcam_bin, stl_models, tmp_path):
    bunny = stl_models / "objects" / "bunny.bin.stl"
    csv = tmp_path / "cl.csv"
    r = subprocess.run([str(gbcam_bin), "cl", str(bunny), "--up", "y", "--fit", "100", "--tool", "ball:6",
                        "--pitch", "2", "--csv", str(csv)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    printed = int(re.search(r"checksum ([0-9a-f]{16})", r.stdout).group(1), 16)

    part = gbcam.load_part(str(bunny), up="y", fit=100)
    cl = gbcam.cl_map(part, "ball:6", pitch=2)
    # Every double of the map, hashed here from the array's bits, against what gbcam printed.
    assert _splitmix_checksum(cl.z) == printed
    assert cl.checksum == printed
    # And the values gbcam wrote (9 decimals), sample for sample on the same grid.
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (cl.z.size, 3)
    xs, ys = cl.grid.xs(), cl.grid.ys()
    np.testing.assert_allclose(rows[:, 0], np.tile(xs, cl.grid.ny), rtol=0, atol=5e-10)
    np.testing.assert_allclose(rows[:, 1], np.repeat(ys, cl.grid.nx), rtol=0, atol=5e-10)
    np.testing.assert_allclose(rows[:, 2], cl.z.ravel(), rtol=0, atol=5e-10)  # 9 decimals written
    assert cl.z.max() > cl.z.min() + 50  # the bunny's ears are in the map, not a flat floor


def test_verify_straight_slot(box_part, tmp_path):
    # A 6 mm flat end mill along y = 10 at z = 7 across the whole box stock: it leaves a slot
    # 6 mm wide and 3 mm deep, which against the box part is a 3 mm gouge along the slot.
    prog = tmp_path / "slot.ngc"
    prog.write_text("G21 G90\nS9000 M3\nG0 X-5 Y10 Z15\nG1 Z7 F300\nG1 X45 F600\nG0 Z15\nM30\n")
    v = gbcam.verify(str(prog), ["flat:6"], stock="box:0,0,0,40,30,10", part=box_part, pitch=0.25)
    grid = v["grid"]
    ys = grid.ys()
    machined = v["machined"]
    assert machined.shape == grid.shape
    in_slot = np.abs(ys - 10) < 3 - 0.25   # rows whose centres the flat bottom covers
    clear = np.abs(ys - 10) > 3 + 0.25      # rows the tool never reaches
    xs = grid.xs()
    cols = (xs > 0) & (xs < 40)
    np.testing.assert_allclose(machined[np.ix_(in_slot, cols)], 7.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(machined[np.ix_(clear, cols)], 10.0, rtol=0, atol=1e-9)
    dev = v["deviation"]
    np.testing.assert_allclose(dev[np.ix_(in_slot, cols)], -3.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dev[np.ix_(clear, cols)], 0.0, rtol=0, atol=1e-9)
    assert v["deviation_stats"]["max_gouge_mm"] == pytest.approx(-3.0, abs=1e-9)
    assert v["failed"] and v["gouges"][0]["depth_mm"] == pytest.approx(3.0, abs=1e-9)
    # Removed: 40 x 6 x 3 mm^3; the stock is sampled at 0.25 mm, so the slot's width is resolved
    # to a pixel row on each side (0.25 / 6 of it).
    assert v["removed_mm3"] == pytest.approx(720.0, rel=0.25 / 6)
    moves = v["moves"]
    assert len(moves["line"]) == len(moves["removed_mm3"]) and moves["removed_mm3"].sum() == pytest.approx(v["removed_mm3"])
    assert v["cycle_time_s"] > 50 / 600 * 60  # at least the 50 mm cut at 600 mm/min


def test_batch_drop_cutter_example(gbcam_bin, source_dir, stl_models, tmp_path):
    gear = stl_models / "objects" / "gearwheel.bin.stl"
    out = tmp_path / "cl.txt"
    example = source_dir / "python" / "examples" / "batch_drop_cutter.py"
    r = subprocess.run([sys.executable, str(example), str(gear), "--diameter", "4", "--step", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "CL points" in r.stdout
    pts = np.loadtxt(out)
    part = gbcam.load_part(str(gear))
    b = part.bounds
    nx = int(np.floor((b["max"][0] - b["min"][0]) / 2)) + 1
    ny = int(np.floor((b["max"][1] - b["min"][1]) / 2)) + 1
    assert pts.shape == (nx * ny, 3)
    # The same points as `gbcam cl` on the same grid (the example writes 6 decimals).
    csv = tmp_path / "cli.csv"
    c = subprocess.run([str(gbcam_bin), "cl", str(gear), "--tool", "ball:4", "--pitch", "2",
                        f"--grid={b['min'][0]!r},{b['min'][1]!r},{nx},{ny}", f"--floor={b['min'][2]!r}", "--csv", str(csv)],
                       capture_output=True, text=True, timeout=300)
    assert c.returncode == 0, c.stderr
    cli = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(pts, cli, rtol=0, atol=5e-7)
    # Independent lower bound (shares no code with gbcam's CL): a 2 mm ball whose tip stands at z
    # must clear every vertex, z >= vertex z + sqrt(R^2 - rho^2) - R for each vertex at rho < R;
    # at the sample coordinates gbcam wrote (9 decimals), with the 6 written decimals of z as the tolerance.
    v, _ = part.mesh()
    R = 2.0
    touching = 0
    for x, y, z in zip(cli[:, 0], cli[:, 1], pts[:, 2]):
        rho2 = (v[:, 0] - x) ** 2 + (v[:, 1] - y) ** 2
        near = rho2 < R * R
        if near.any():
            bound = (v[near, 2] + np.sqrt(R * R - rho2[near]) - R).max()
            assert z >= bound - 1e-6, (x, y, z, bound)
            touching += z <= bound + 1e-6
    assert touching > 5  # and the bound is met with equality where the ball rests on a vertex
