"""gbcam from Python: parts, G-buffers, CL maps and verification as NumPy arrays.

The functions call the library the gbcam command runs on (cam::jobs), so a CL map computed here is
the one `gbcam cl` writes, to the last bit, for the same part, tool, grid and options.

    import gbcam
    part = gbcam.load_part("bunny.stl", up="y", fit=100)      # mesh, .csg/.toml CSG, .nrrd volume
    grid = gbcam.Grid.covering(0, 0, 100, 100, 0.5)            # or Grid(x0, y0, pitch, nx, ny)
    cl = gbcam.cl_map(part, "ball:6", grid)                    # every --tool spec; kind="exact" etc.
    cl.z          # (ny, nx) float64: tip z of sample (i, j) at cl.z[j, i]
    g = gbcam.gbuffer(part, grid)                              # g.depth, g.normal, g.object, g.face
    v = gbcam.verify("part.ngc", ["ball:6"], stock="box:0,0,0,100,100,30", part=part, pitch=0.2)
    v["deviation"]  # machined - part, mm (NaN where not compared)

Arrays are indexed [j, i] (row j at y = grid.y0 + (j + 0.5) * grid.pitch, column i likewise in x);
grid.xs() and grid.ys() give the sample coordinates. Errors (a file that does not parse, a bad
tool spec, an impossible grid) raise gbcam.Error, a ValueError carrying gbcam's message (with
file:line:col for text inputs). Lengths are millimetres throughout.
"""
from ._gbcam import (  # noqa: F401  (the public names)
    ClMap,
    Error,
    GBuffer,
    Grid,
    Part,
    __version__,
    cl_map,
    csg_part,
    gbuffer,
    load_part,
    mesh_part,
    tool_spec,
    verify,
    volume_part,
)

__all__ = [
    "ClMap", "Error", "GBuffer", "Grid", "Part", "__version__", "cl_map", "csg_part", "gbuffer",
    "load_part", "mesh_part", "tool_spec", "verify", "volume_part",
]
