"""Parts from arrays, CSG text and volume samples, and their G-buffers, against closed forms."""
import numpy as np
import pytest

import gbcam
from conftest import box_arrays


def test_import_names_the_version():
    assert gbcam.__version__.count(".") == 2


def test_box_gbuffer_depth_normal_ids(box_part):
    assert box_part.kind == "mesh" and box_part.triangles == 12 and box_part.closed
    assert box_part.bounds == {"min": (0.0, 0.0, 0.0), "max": (40.0, 30.0, 10.0)}
    # Two pixels of margin around the box, at a pitch that puts no centre on an edge.
    grid = gbcam.Grid(-2.0, -2.0, 0.5, 88, 68)
    g = gbcam.gbuffer(box_part, grid)
    assert g.depth.shape == (68, 88) and g.depth.dtype == np.float64
    assert g.normal.shape == (68, 88, 3) and g.normal.dtype == np.float32
    xs, ys = grid.xs(), grid.ys()
    inside = (ys[:, None] > 0) & (ys[:, None] < 30) & (xs[None, :] > 0) & (xs[None, :] < 40)
    assert inside.sum() == 80 * 60
    # The top face is the plane z = 10: its barycentric interpolation is exact to rounding.
    np.testing.assert_allclose(g.depth[inside], 10.0, rtol=0, atol=1e-12)
    assert np.all(np.isneginf(g.depth[~inside]))
    n = g.normal[inside]
    np.testing.assert_allclose(n, np.broadcast_to([0, 0, 1], n.shape), rtol=0, atol=1e-6)  # float32 normals
    assert np.all(g.normal[~inside] == 0)
    assert np.all(g.object[inside] == 0) and np.all(g.object[~inside] == -1)
    assert set(np.unique(g.face[inside])) == {2, 3}  # the two top triangles
    assert g.pixels_hit == 80 * 60


def test_csg_sphere_depth_is_the_sphere():
    part = gbcam.csg_part("[part]\ncsg = { sphere = 10 }\n", name="sphere.toml")
    assert part.kind == "csg"
    g = gbcam.gbuffer(part, pitch=0.5)
    xs, ys = g.grid.xs(), g.grid.ys()
    rho2 = xs[None, :] ** 2 + ys[:, None] ** 2
    hit = np.isfinite(g.depth)
    # Every hit lies on one sphere about the origin: the ray-sphere interval is solved in closed
    # form (rounding only: 1e-11 mm), of radius 10 mm grown by the CSG regularization
    # (ARCHITECTURE.md: 1e-9 of the part's size per operand, here ~1e-8 mm; at most 1e-7).
    radius = np.sqrt(g.depth[hit] ** 2 + rho2[hit])
    assert radius.max() - radius.min() < 1e-11
    assert 0 <= radius.min() - 10 <= 1e-7
    # Hit exactly where the pixel centre is inside the (grown) disc.
    assert np.array_equal(hit, rho2 <= radius.min() ** 2)
    np.testing.assert_array_equal(g.depth[~hit], -np.inf)


def test_volume_linear_field_has_a_planar_top():
    # f = 20 - z - 0.25 x on a 1 mm lattice; solid where f >= 10: the top is z = 10 - 0.25 x.
    # A trilinear interpolant reproduces a linear field exactly, and the crossing along each
    # vertical line is solved in closed form: rounding only.
    k, j, i = np.meshgrid(np.arange(21), np.arange(11), np.arange(21), indexing="ij")
    values = (20.0 - k - 0.25 * i).astype(np.float32)
    part = gbcam.volume_part(values, origin=(0, 0, 0), spacing=(1, 1, 1), iso=10.0)
    assert part.kind == "volume"
    grid = gbcam.Grid(0.0, 0.0, 0.5, 40, 20)
    g = gbcam.gbuffer(part, grid)
    want = 10.0 - 0.25 * grid.xs()
    np.testing.assert_allclose(g.depth, np.broadcast_to(want, (20, 40)), rtol=0, atol=1e-9)


def test_part_mesh_round_trips_the_arrays(box_part):
    v, t = box_part.mesh()
    v0, t0 = box_arrays()
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(t, t0)


def test_open_mesh_is_capped_unless_kept():
    v, t = box_arrays()
    open_t = t[2:]  # the bottom removed: a square hole of 4 boundary edges
    capped = gbcam.mesh_part(v, open_t)
    assert capped.holes_capped == 1 and capped.closed
    assert any("holes capped" in w for w in capped.warnings)
    kept = gbcam.mesh_part(v, open_t, keep_holes=True)
    assert kept.holes_capped == 0 and not kept.closed


def test_bad_inputs_raise_gbcam_error(tmp_path):
    v, t = box_arrays()
    bad = v.copy()
    bad[3, 2] = np.nan
    with pytest.raises(gbcam.Error, match="vertex 3 is not finite"):
        gbcam.mesh_part(bad, t)
    with pytest.raises(gbcam.Error, match="outside"):
        gbcam.mesh_part(v, t + 8)
    with pytest.raises(gbcam.Error, match=r"shape\.toml:2:"):
        gbcam.csg_part("[part]\ncsg = { sphere = }\n", name="shape.toml")
    with pytest.raises(gbcam.Error, match="missing.stl"):
        gbcam.load_part(str(tmp_path / "missing.stl"))
    with pytest.raises(gbcam.Error):
        gbcam.volume_part(np.full((2, 2, 2), np.nan, dtype=np.float32))
    with pytest.raises(gbcam.Error, match="spacing must be > 0"):
        gbcam.volume_part(np.ones((2, 2, 2), dtype=np.float32), spacing=(1, 0, 1), iso=0.5)
    with pytest.raises(gbcam.Error, match="no sample reaches"):
        gbcam.volume_part(np.zeros((2, 2, 2), dtype=np.float32), iso=0.5)
    with pytest.raises(gbcam.Error, match="no triangles"):
        gbcam.mesh_part(v, np.zeros((0, 3), dtype=np.int64))
    with pytest.raises(gbcam.Error, match="empty"):  # an OpenSCAD export with no object
        gbcam.csg_part("group();\n", format="openscad", name="nothing.csg")
    with pytest.raises(gbcam.Error, match="pitch"):
        gbcam.Grid(0, 0, -1, 10, 10)
    assert issubclass(gbcam.Error, ValueError)
