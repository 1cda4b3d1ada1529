// The Python module gbcam._gbcam (re-exported by the package gbcam): parts, G-buffers, CL maps and
// verification as NumPy arrays. It parses arguments, calls cam::jobs — the functions the gbcam
// command calls, so a CL map here is `gbcam cl`'s to the last bit — and hands results over as
// arrays. A failed gbuf::Status becomes gbcam.Error (a ValueError) carrying the status text.
//
// Arrays: a plane on a Grid is indexed [j, i] (row j, column i), shape (ny, nx), row 0 at the
// lowest y; sample (i, j) lies at (grid.x0 + (i + ½)·pitch, grid.y0 + (j + ½)·pitch). The arrays
// own their memory (the plane is moved into them, not copied). The GIL is released while the
// kernels run (they use every core through oneTBB).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "gbuf/base/number_format.h"
#include "gbuf/base/status.h"
#include "gbuf/csg_io.h"
#include "gbuf/gbuffer.h"
#include "gbuf/grid.h"
#include "gbuf/mesh.h"
#include "gbuf/raster.h"
#include "gbuf/volume.h"
#include "jobs/cl_map.h"
#include "jobs/cl_tiles.h"
#include "jobs/job.h"
#include "jobs/part.h"
#include "jobs/tool_library.h"
#include "jobs/verify.h"
#include "postproc/dialect.h"
#include "postproc/machine.h"

namespace py = pybind11;

namespace gbcampy {

// What a failed Status becomes in Python (registered as gbcam.Error).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

[[noreturn]] void Raise(const gbuf::Status& s) { throw Error(s.ToString()); }
[[noreturn]] void Raise(const std::string& message) { throw Error(message); }

template <class T>
T Take(gbuf::Expected<T>&& e) {
  if (!e.ok()) Raise(e.status());
  return std::move(e).value();
}

// A plane as an array that owns it: the Raster is moved to the heap and freed with the array.
template <class T>
py::array PlaneArray(gbuf::Raster<T>&& r) {
  auto* held = new gbuf::Raster<T>(std::move(r));
  py::capsule owner(held, [](void* p) { delete static_cast<gbuf::Raster<T>*>(p); });
  const py::ssize_t nx = held->nx(), ny = held->ny();
  return py::array_t<T>({ny, nx}, {nx * static_cast<py::ssize_t>(sizeof(T)), static_cast<py::ssize_t>(sizeof(T))},
                        held->values().data(), owner);
}

// Normals: (ny, nx, 3) float32.
py::array NormalArray(gbuf::Raster<gbuf::Normal3f>&& r) {
  static_assert(sizeof(gbuf::Normal3f) == 3 * sizeof(float), "Normal3f is three packed floats");
  auto* held = new gbuf::Raster<gbuf::Normal3f>(std::move(r));
  py::capsule owner(held, [](void* p) { delete static_cast<gbuf::Raster<gbuf::Normal3f>*>(p); });
  const py::ssize_t nx = held->nx(), ny = held->ny(), f = sizeof(float);
  return py::array_t<float>({ny, nx, py::ssize_t{3}}, {nx * 3 * f, 3 * f, f},
                            reinterpret_cast<float*>(held->values().data()), owner);
}

gbuf::Placement PlacementOf(const std::string& up, double scale, double fitMm) {
  if (up != "z" && up != "y") Raise("up must be 'z' or 'y', got '" + up + "'");
  if (!std::isfinite(scale) || scale <= 0) Raise("scale must be > 0");
  if (!std::isfinite(fitMm) || fitMm < 0) Raise("fit must be >= 0 mm");
  jobs::PartRef r;  // the placement a job file's [job] up/scale/fit and the command line give
  r.up = up;
  r.scale = scale;
  r.fitMm = fitMm;
  return r.Placement();
}

// Python holds parts by shared_ptr (pybind11 wants a non-const holder); nothing here mutates one.
using PartPtr = std::shared_ptr<jobs::Part>;

PartPtr Hold(jobs::Part&& p) { return std::make_shared<jobs::Part>(std::move(p)); }

double CheckPitch(double pitch, const char* name) {
  if (!std::isfinite(pitch) || pitch <= 0) Raise(std::string(name) + " must be > 0 mm, got " + gbuf::FormatFixed(pitch, 6));
  if (pitch < 1e-4) Raise(std::string(name) + " below 0.1 µm is not supported");
  return pitch;
}

void CheckGrid(const gbuf::Grid& g) {
  if (auto s = g.Validate(int64_t{256} << 20); !s.ok()) Raise(s);
}

// The grid of samples when none is given: the part's XY bounding box at the pitch (gbcam cl's).
gbuf::Grid GridFor(const jobs::Part& part, const std::optional<gbuf::Grid>& grid, std::optional<double> pitch) {
  if (grid) {
    CheckPitch(grid->h, "grid.pitch");
    if (pitch && *pitch != grid->h) Raise("give a grid or a pitch, not both with different pitches");
    CheckGrid(*grid);
    return *grid;
  }
  if (!pitch) Raise("give a grid (gbcam.Grid) or a pitch in mm");
  CheckPitch(*pitch, "pitch");
  const gbuf::Bbox3& bb = part.stats.bounds;
  const gbuf::Grid g = gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), *pitch);
  CheckGrid(g);
  return g;
}

cam::Cutter ToolOf(const std::string& spec, const std::optional<std::string>& libraryPath) {
  std::optional<jobs::ToolLibrary> lib;
  if (libraryPath) lib = Take(jobs::LoadToolLibrary(*libraryPath));
  return Take(jobs::ResolveTool(spec, lib ? &*lib : nullptr));
}

py::dict Bounds(const gbuf::Bbox3& b) {
  py::dict d;
  d["min"] = py::make_tuple(b.min.x(), b.min.y(), b.min.z());
  d["max"] = py::make_tuple(b.max.x(), b.max.y(), b.max.z());
  return d;
}

// ---------------------------------------------------------------------------------- results

struct GBufferResult {
  gbuf::Grid grid;
  py::array depth, normal, object, face, depthHi;
  gbuf::RenderStats stats;
};

struct ClMapOut {
  gbuf::Grid grid;
  py::array z, lo, hi;
  std::string kind, tool;
  double floorZ = 0;
  cam::ClBound bound;
  uint64_t checksum = 0;
  int64_t meshTriangles = 0;
  double meshDeltaMm = 0;
  int64_t ringRaised = 0;
};

// ---------------------------------------------------------------------------------- functions

PartPtr LoadPartPy(const std::string& path, const std::string& up, double scale, double fitMm, bool keepHoles,
                   std::optional<double> iso) {
  if (iso && !std::isfinite(*iso)) Raise("iso must be a finite value");
  const gbuf::Placement pl = PlacementOf(up, scale, fitMm);
  py::gil_scoped_release unlocked;
  return Hold(Take(jobs::LoadPart(path, pl, !keepHoles, iso ? *iso : std::nan(""))));
}

PartPtr MeshPartPy(const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
                   const py::array_t<int64_t, py::array::c_style | py::array::forcecast>& triangles, const std::string& name,
                   bool keepHoles, const std::string& up, double scale, double fitMm) {
  if (vertices.ndim() != 2 || vertices.shape(1) != 3) Raise("vertices must be an (n, 3) array of mm");
  if (triangles.ndim() != 2 || triangles.shape(1) != 3) Raise("triangles must be an (m, 3) array of vertex indices");
  gbuf::Mesh mesh;
  auto v = vertices.unchecked<2>();
  mesh.vertices.reserve(static_cast<size_t>(v.shape(0)));
  for (py::ssize_t k = 0; k < v.shape(0); ++k) mesh.vertices.emplace_back(v(k, 0), v(k, 1), v(k, 2));
  auto t = triangles.unchecked<2>();
  mesh.triangles.reserve(static_cast<size_t>(t.shape(0)));
  for (py::ssize_t k = 0; k < t.shape(0); ++k) {
    std::array<int32_t, 3> tri;
    for (int c = 0; c < 3; ++c) {
      const int64_t idx = t(k, c);
      if (idx < 0 || idx >= v.shape(0))
        Raise(name + ": triangle " + std::to_string(k) + " names vertex " + std::to_string(idx) + ", outside [0, " +
              std::to_string(v.shape(0)) + ")");
      tri[static_cast<size_t>(c)] = static_cast<int32_t>(idx);
    }
    mesh.triangles.push_back(tri);
  }
  const gbuf::Placement pl = PlacementOf(up, scale, fitMm);
  py::gil_scoped_release unlocked;
  return Hold(Take(jobs::MakeMeshPart(std::move(mesh), pl, !keepHoles, name)));
}

PartPtr CsgPartPy(const std::string& text, const std::string& format, const std::string& name, const std::string& up,
                  double scale, double fitMm) {
  const gbuf::Placement pl = PlacementOf(up, scale, fitMm);
  gbuf::Expected<gbuf::CsgTree> tree = gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "");
  if (format == "toml") {
    tree = gbuf::ParseCsgToml(text, name);
  } else if (format == "openscad") {
    tree = gbuf::ParseOpenScadCsg(text, name);
  } else {
    Raise("format must be 'toml' (gbcam's CSG TOML) or 'openscad' (OpenSCAD's .csg export), got '" + format + "'");
  }
  return Hold(Take(jobs::MakeCsgPart(Take(std::move(tree)), pl, name, format == "toml" ? "csg-toml" : "openscad-csg")));
}

PartPtr VolumePartPy(const py::array_t<float, py::array::c_style | py::array::forcecast>& values,
                     std::array<double, 3> origin, std::array<double, 3> spacing, std::optional<double> iso,
                     const std::string& name, double scale, double fitMm) {
  if (values.ndim() != 3) Raise("values must be a 3-D array indexed [k, j, i] (z, y, x)");
  if (iso && !std::isfinite(*iso)) Raise("iso must be a finite value");
  gbuf::Volume vol;
  vol.nz = static_cast<int>(values.shape(0));
  vol.ny = static_cast<int>(values.shape(1));
  vol.nx = static_cast<int>(values.shape(2));
  vol.values.assign(values.data(), values.data() + values.size());
  vol.origin = Eigen::Vector3d(origin[0], origin[1], origin[2]);
  vol.spacing = Eigen::Vector3d(spacing[0], spacing[1], spacing[2]);
  vol.source = name;
  const gbuf::Placement pl = PlacementOf("z", scale, fitMm);
  py::gil_scoped_release unlocked;
  return Hold(Take(jobs::MakeVolumePart(std::move(vol), pl, iso ? *iso : std::nan(""), name)));
}

std::unique_ptr<GBufferResult> GBufferPy(const PartPtr& part, const std::optional<gbuf::Grid>& grid,
                                         std::optional<double> pitch, bool conservative) {
  auto out = std::make_unique<GBufferResult>();
  out->grid = GridFor(*part, grid, pitch);
  if (conservative && !jobs::HasConservativePlane(*part))
    Raise("this part has no conservative plane (a CSG tree with polyhedra): conservative=False");
  gbuf::GBuffer gb;
  {
    py::gil_scoped_release unlocked;
    jobs::RenderPartInto(*part, out->grid, gb, &out->stats, conservative);
  }
  out->depth = PlaneArray(std::move(gb.depth));
  out->normal = NormalArray(std::move(gb.normal));
  out->object = PlaneArray(std::move(gb.object));
  out->face = PlaneArray(std::move(gb.face));
  if (conservative) out->depthHi = PlaneArray(std::move(gb.depthHi));
  return out;
}

std::unique_ptr<ClMapOut> ClMapPy(const PartPtr& part, const std::string& toolSpec, const std::optional<gbuf::Grid>& grid,
                                  std::optional<double> pitch, const std::optional<std::string>& kind,
                                  std::optional<double> floorZ, std::optional<double> depthPitch, double exactFn,
                                  bool oracle, bool interval, const std::optional<std::string>& toolLibrary) {
  // gbcam cl's request, value for value (app/src/commands.cpp RunCl).
  jobs::ClMapRequest rq;
  rq.part = part.get();
  rq.tool = ToolOf(toolSpec, toolLibrary);
  if (!(exactFn >= 8 && exactFn <= 1024)) Raise("exact_fn must be in [8, 1024], got " + gbuf::FormatFixed(exactFn, 3));
  if (!kind) {
    rq.kind = part->kind == jobs::PartKind::kVolume ? cam::ClKind::kCertified : cam::ClKind::kExact;
  } else {
    auto k = cam::ParseClKind(*kind);
    if (!k.ok()) Raise("kind: " + k.status().message());
    rq.kind = *k;
  }
  if (oracle && rq.kind != cam::ClKind::kExact) Raise("oracle computes the exact CL per point: use it with kind='exact'");
  rq.grid = GridFor(*part, grid, pitch);
  if (depthPitch && !(*depthPitch > 0)) Raise("depth_pitch must be > 0 mm");
  rq.depthPitchMm = depthPitch ? CheckPitch(*depthPitch, "depth_pitch") : rq.grid.h;
  rq.exactFn = exactFn;
  rq.oracle = oracle;
  rq.interval = interval;
  if (floorZ && !std::isfinite(*floorZ)) Raise("floor must be a finite height in mm");
  rq.floorZ = floorZ ? *floorZ : part->stats.bounds.min.z();
  gbuf::Expected<jobs::ClMapResult> res = gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "");
  {
    py::gil_scoped_release unlocked;
    res = jobs::ComputeClMap(rq);
  }
  jobs::ClMapResult r = Take(std::move(res));
  auto out = std::make_unique<ClMapOut>();
  out->grid = rq.grid;
  out->checksum = jobs::MapChecksum(r.cl);
  out->z = PlaneArray(std::move(r.cl));
  if (interval) {
    out->lo = PlaneArray(std::move(r.lo));
    out->hi = PlaneArray(std::move(r.hi));
  }
  out->kind = cam::ClKindName(rq.kind);
  out->tool = rq.tool.Spec();
  out->floorZ = rq.floorZ;
  out->bound = r.bound;
  out->meshTriangles = r.meshTriangles;
  out->meshDeltaMm = r.meshDeltaMm;
  out->ringRaised = r.ringRaised;
  return out;
}

py::dict Deviation(const cam::DeviationStats& d) {
  py::dict o;
  o["pixels"] = d.pixels;
  o["max_gouge_mm"] = d.maxGougeMm;
  o["gouge_at"] = py::make_tuple(d.gougeX, d.gougeY);
  o["gouge_pixels"] = d.gougePixels;
  o["max_leftover_mm"] = d.maxLeftoverMm;
  o["p95_leftover_mm"] = d.p95LeftoverMm;
  o["mean_leftover_mm"] = d.meanLeftoverMm;
  return o;
}

py::dict VerifyPy(const std::string& program, const std::vector<std::string>& tools, const std::string& stock,
                  const PartPtr& part, double pitch, std::optional<double> stockFloor, double gougeTol,
                  const std::string& from, const std::optional<std::string>& toolLibrary, const std::string& machine) {
  // gbcam verify's job (app/src/commands.cpp RunVerify), without feed control and files.
  jobs::VerifyJob job;
  job.programPath = program;
  if (!postproc::FindDialect(from)) Raise("unknown dialect '" + from + "' (" + postproc::DialectList() + ")");
  job.from = from;
  job.stock = Take(jobs::ParseStockSpec(stock));
  if (stockFloor && !std::isfinite(*stockFloor)) Raise("stock_floor must be a finite height in mm");
  job.stockFloorZ = stockFloor;
  std::optional<jobs::ToolLibrary> lib;
  if (toolLibrary) {
    lib = Take(jobs::LoadToolLibrary(*toolLibrary));
    job.tools.tools = lib->byNumber;
  }
  if (tools.empty() && !lib) Raise("tools: give SPEC or N=SPEC for the tools the program uses, or a tool_library");
  for (const std::string& t : tools)
    if (auto s = jobs::AddToolArg(t, job.tools, lib ? &*lib : nullptr); !s.ok()) Raise(s);
  if (pitch != 0 || job.stock.kind != jobs::StockSpec::Kind::kSaved) CheckPitch(pitch, "pitch");
  job.pitchMm = pitch;
  if (!(gougeTol >= 0) || !std::isfinite(gougeTol)) Raise("gouge_tol must be >= 0 mm");
  job.gougeTolMm = gougeTol;
  const postproc::Machine* m = postproc::FindMachine(machine);
  if (!m) Raise("unknown machine '" + machine + "' (a built-in machine profile name)");
  job.machine = *m;
  if (part) job.part = *part;
  gbuf::Expected<jobs::VerifyOutcome> res = gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "");
  {
    py::gil_scoped_release unlocked;
    res = jobs::RunVerify(job);
  }
  jobs::VerifyOutcome r = Take(std::move(res));
  py::dict o;
  o["grid"] = r.grid;
  o["floor_z"] = r.floorZ;
  o["stock_volume_mm3"] = r.stockVolumeMm3;
  o["machined"] = PlaneArray(std::move(r.machined));
  o["has_part"] = r.program.hasPart;
  o["deviation"] = r.program.hasPart ? py::object(PlaneArray(std::move(r.deviation))) : py::object(py::none());
  if (r.program.hasPart) {
    o["deviation_stats"] = Deviation(r.program.deviation);
    o["scallop_stats"] = Deviation(r.program.scallop);
  } else {
    o["deviation_stats"] = py::none();
    o["scallop_stats"] = py::none();
  }
  py::list gouges;
  for (const cam::Gouge& g : r.program.gouges) {
    py::dict d;
    d["depth_mm"] = g.depthMm;
    d["at"] = py::make_tuple(g.x, g.y);
    d["pixels"] = g.pixels;
    d["move"] = g.move;
    gouges.append(d);
  }
  o["gouges"] = gouges;
  py::list collisions;
  for (const cam::Collision& c : r.program.sim.collisions) {
    py::dict d;
    d["kind"] = cam::CollisionKindName(c.kind);
    d["move"] = c.move;
    d["line"] = c.line;
    d["at"] = py::make_tuple(c.x, c.y);
    d["depth_mm"] = c.depthMm;
    collisions.append(d);
  }
  o["collisions"] = collisions;
  // Per motion move, in program order: arrays of equal length.
  const auto& mv = r.program.sim.moves;
  const py::ssize_t n = static_cast<py::ssize_t>(mv.size());
  py::array_t<int64_t> line(n), move(n);
  py::array_t<double> removed(n), mrr(n), axial(n), radial(n), length(n), feed(n);
  for (py::ssize_t k = 0; k < n; ++k) {
    const cam::MoveLoad& l = mv[static_cast<size_t>(k)];
    move.mutable_at(k) = l.move;
    line.mutable_at(k) = l.line;
    removed.mutable_at(k) = l.removedMm3;
    mrr.mutable_at(k) = l.mrrMm3PerMin;
    axial.mutable_at(k) = l.axialDepthMm;
    radial.mutable_at(k) = l.radialWidthMm;
    length.mutable_at(k) = l.lengthMm;
    feed.mutable_at(k) = l.feedMmPerMin;
  }
  py::dict loads;
  loads["move"] = move;
  loads["line"] = line;
  loads["length_mm"] = length;
  loads["feed_mm_per_min"] = feed;
  loads["removed_mm3"] = removed;
  loads["mrr_mm3_per_min"] = mrr;
  loads["axial_depth_mm"] = axial;
  loads["radial_width_mm"] = radial;
  o["moves"] = loads;
  o["removed_mm3"] = r.program.sim.removedMm3;
  o["cycle_time_s"] = r.program.time.totalS;
  o["lines"] = r.program.lines;
  o["warnings"] = r.program.warnings;
  o["failed"] = r.program.Failed();
  return o;
}

}  // namespace gbcampy

PYBIND11_MODULE(_gbcam, m) {
  using namespace gbcampy;
  m.doc() = "gbcam: parts, G-buffers, CL maps and verification as NumPy arrays (see the package docstring)";
  m.attr("__version__") = GBCAM_VERSION;
  py::register_exception<Error>(m, "Error", PyExc_ValueError);

  py::class_<gbuf::Grid>(m, "Grid",
                         "A grid of samples: corner (x0, y0) in mm, pitch in mm, nx × ny pixels; sample (i, j) at the "
                         "pixel centre (x0 + (i + ½)·pitch, y0 + (j + ½)·pitch). Arrays on it are indexed [j, i].")
      .def(py::init([](double x0, double y0, double pitch, int nx, int ny) {
             if (!std::isfinite(x0) || !std::isfinite(y0)) Raise("grid corner must be finite");
             CheckPitch(pitch, "pitch");
             const gbuf::Grid g{x0, y0, pitch, nx, ny};
             CheckGrid(g);
             return g;
           }),
           py::arg("x0"), py::arg("y0"), py::arg("pitch"), py::arg("nx"), py::arg("ny"))
      .def_static(
          "from_sample_origin",
          [](double cx0, double cy0, double pitch, int nx, int ny) {
            if (!std::isfinite(cx0) || !std::isfinite(cy0)) Raise("grid origin must be finite");
            CheckPitch(pitch, "pitch");
            const gbuf::Grid g = gbuf::Grid::FromSampleOrigin(cx0, cy0, pitch, nx, ny);
            CheckGrid(g);
            return g;
          },
          "The grid whose sample (0, 0) is centred at (cx0, cy0): gbcam's --grid X0,Y0,NX,NY.", py::arg("cx0"),
          py::arg("cy0"), py::arg("pitch"), py::arg("nx"), py::arg("ny"))
      .def_static(
          "covering",
          [](double xmin, double ymin, double xmax, double ymax, double pitch) {
            CheckPitch(pitch, "pitch");
            if (!(xmin <= xmax) || !(ymin <= ymax) || !std::isfinite(xmin) || !std::isfinite(ymin) ||
                !std::isfinite(xmax) || !std::isfinite(ymax))
              Raise("covering needs finite xmin <= xmax, ymin <= ymax");
            const gbuf::Grid g = gbuf::Grid::Covering(xmin, ymin, xmax, ymax, pitch);
            CheckGrid(g);
            return g;
          },
          "The grid gbcam uses for a part's XY box at a pitch.", py::arg("xmin"), py::arg("ymin"), py::arg("xmax"),
          py::arg("ymax"), py::arg("pitch"))
      .def_readonly("x0", &gbuf::Grid::x0)
      .def_readonly("y0", &gbuf::Grid::y0)
      .def_readonly("pitch", &gbuf::Grid::h)
      .def_readonly("nx", &gbuf::Grid::nx)
      .def_readonly("ny", &gbuf::Grid::ny)
      .def_property_readonly("shape", [](const gbuf::Grid& g) { return py::make_tuple(g.ny, g.nx); })
      .def(
          "xs", [](const gbuf::Grid& g) {
            py::array_t<double> a(g.nx);
            for (int i = 0; i < g.nx; ++i) a.mutable_at(i) = g.cx(i);
            return a;
          },
          "Sample x of each column (mm), as gbcam computes it.")
      .def(
          "ys", [](const gbuf::Grid& g) {
            py::array_t<double> a(g.ny);
            for (int j = 0; j < g.ny; ++j) a.mutable_at(j) = g.cy(j);
            return a;
          },
          "Sample y of each row (mm).")
      .def("__repr__", [](const gbuf::Grid& g) {
        return "Grid(x0=" + gbuf::FormatFixed(g.x0, 6) + ", y0=" + gbuf::FormatFixed(g.y0, 6) + ", pitch=" +
               gbuf::FormatFixed(g.h, 6) + ", nx=" + std::to_string(g.nx) + ", ny=" + std::to_string(g.ny) + ")";
      });

  py::class_<jobs::Part, PartPtr>(m, "Part", "A part: a mesh, a CSG tree or a volume, placed on the machine (mm, Z up).")
      .def_property_readonly("kind", [](const jobs::Part& p) { return std::string(jobs::PartKindName(p.kind)); })
      .def_readonly("source", &jobs::Part::source)
      .def_readonly("format", &jobs::Part::format)
      .def_readonly("warnings", &jobs::Part::warnings)
      .def_readonly("holes_capped", &jobs::Part::holesCapped)
      .def_property_readonly("bounds", [](const jobs::Part& p) { return Bounds(p.stats.bounds); })
      .def_property_readonly("triangles", [](const jobs::Part& p) { return p.stats.triangles; },
                             "Triangles machined (0 for CSG and volume parts).")
      .def_property_readonly("closed", [](const jobs::Part& p) { return p.kind == jobs::PartKind::kMesh && p.stats.closed(); })
      .def(
          "mesh",
          [](const jobs::Part& p) {
            const py::ssize_t nv = static_cast<py::ssize_t>(p.mesh.vertices.size());
            const py::ssize_t nt = static_cast<py::ssize_t>(p.mesh.triangles.size());
            py::array_t<double> v({nv, py::ssize_t{3}});
            py::array_t<int32_t> t({nt, py::ssize_t{3}});
            for (py::ssize_t k = 0; k < nv; ++k)
              for (int c = 0; c < 3; ++c) v.mutable_at(k, c) = p.mesh.vertices[static_cast<size_t>(k)][c];
            for (py::ssize_t k = 0; k < nt; ++k)
              for (int c = 0; c < 3; ++c) t.mutable_at(k, c) = p.mesh.triangles[static_cast<size_t>(k)][static_cast<size_t>(c)];
            return py::make_tuple(v, t);
          },
          "(vertices (n, 3) mm, triangles (m, 3)) as machined (holes capped); empty for CSG and volume parts.")
      .def("__repr__", [](const jobs::Part& p) {
        return "<gbcam.Part " + std::string(jobs::PartKindName(p.kind)) + " '" + p.source + "'>";
      });

  m.def("load_part", &LoadPartPy,
        "Reads a part by its extension, as gbcam's commands do: .csg (OpenSCAD) or .toml (CSG), .nrrd/.nhdr (volume, "
        "solid where samples >= iso; None: halfway between min and max), anything else a mesh (STL/OBJ/OFF/PLY, holes "
        "capped unless keep_holes). up='y' turns a Y-up file Z-up; fit > 0 scales the largest extent to fit mm and "
        "moves the part to the origin.",
        py::arg("path"), py::arg("up") = "z", py::arg("scale") = 1.0, py::arg("fit") = 0.0, py::arg("keep_holes") = false,
        py::arg("iso") = py::none());
  m.def("mesh_part", &MeshPartPy,
        "A mesh part from arrays: vertices (n, 3) in mm, triangles (m, 3) vertex indices, counter-clockwise seen from "
        "outside. Placed and capped as load_part does a mesh file.",
        py::arg("vertices"), py::arg("triangles"), py::arg("name") = "arrays", py::arg("keep_holes") = false,
        py::arg("up") = "z", py::arg("scale") = 1.0, py::arg("fit") = 0.0);
  m.def("csg_part", &CsgPartPy,
        "A CSG part from text: format='toml' (gbcam's [part] csg = ... form) or 'openscad' (OpenSCAD's .csg export). "
        "Errors name `name`:line:col.",
        py::arg("text"), py::arg("format") = "toml", py::arg("name") = "<string>", py::arg("up") = "z",
        py::arg("scale") = 1.0, py::arg("fit") = 0.0);
  m.def("volume_part", &VolumePartPy,
        "A volume part from samples values[k, j, i] (z, y, x) at origin + (i, j, k)·spacing mm; solid where the "
        "trilinear interpolant >= iso (None: halfway between the smallest and largest sample).",
        py::arg("values"), py::arg("origin") = std::array<double, 3>{0, 0, 0},
        py::arg("spacing") = std::array<double, 3>{1, 1, 1}, py::arg("iso") = py::none(), py::arg("name") = "array",
        py::arg("scale") = 1.0, py::arg("fit") = 0.0);

  py::class_<GBufferResult>(m, "GBuffer",
                            "The part rendered along -Z: depth (ny, nx) float64 mm (-inf: no hit), normal (ny, nx, 3) "
                            "float32 ((0,0,0): no hit), object and face (ny, nx) int32 (-1: no hit), depth_hi (the "
                            "conservative max over each cell, with conservative=True, else None).")
      .def_readonly("grid", &GBufferResult::grid)
      .def_readonly("depth", &GBufferResult::depth)
      .def_readonly("normal", &GBufferResult::normal)
      .def_readonly("object", &GBufferResult::object)
      .def_readonly("face", &GBufferResult::face)
      .def_property_readonly("depth_hi", [](const GBufferResult& g) -> py::object {
        if (!g.depthHi) return py::none();
        return g.depthHi;
      })
      .def_property_readonly("pixels_hit", [](const GBufferResult& g) { return g.stats.pixelsHit; });
  m.def("gbuffer", &GBufferPy, "The part's G-buffer on a grid (or on the part's XY box at a pitch).", py::arg("part"),
        py::arg("grid") = py::none(), py::kw_only(), py::arg("pitch") = py::none(), py::arg("conservative") = false);

  py::class_<ClMapOut>(m, "ClMap",
                       "Cutter-tip heights z (ny, nx) float64 mm on grid, as `gbcam cl` computes them; lo/hi the "
                       "certified interval (interval=True), else None.")
      .def_readonly("grid", &ClMapOut::grid)
      .def_readonly("z", &ClMapOut::z)
      .def_property_readonly("lo", [](const ClMapOut& c) -> py::object { return c.lo ? py::object(c.lo) : py::none(); })
      .def_property_readonly("hi", [](const ClMapOut& c) -> py::object { return c.hi ? py::object(c.hi) : py::none(); })
      .def_readonly("kind", &ClMapOut::kind)
      .def_readonly("tool", &ClMapOut::tool, "The tool as a spec string (the form --tool reads).")
      .def_readonly("floor_z", &ClMapOut::floorZ)
      .def_readonly("checksum", &ClMapOut::checksum,
                    "The map's checksum as `gbcam cl` prints it (a sum of mixed sample bits and indices).")
      .def_property_readonly("bound", [](const ClMapOut& c) {
        py::dict d;
        d["below_mm"] = c.bound.belowMm;
        d["above_mm"] = c.bound.aboveMm;
        d["what"] = c.bound.what;
        return d;
      })
      .def_readonly("mesh_triangles", &ClMapOut::meshTriangles)
      .def_readonly("mesh_delta_mm", &ClMapOut::meshDeltaMm)
      .def_readonly("ring_raised", &ClMapOut::ringRaised);
  m.def("cl_map", &ClMapPy,
        "The CL map of a part for a tool (any --tool spec: 'ball:6', 'bull:10:1,flutes=4', 'vee:6:90', ... or a "
        "library tool with tool_library) on a grid or the part's XY box at a pitch. kind: 'exact' (meshes and CSG "
        "parts' default), 'certified' (volumes' default) or 'sampled'; floor: the lowest tip z (default: the part's "
        "bottom); the same request and result as `gbcam cl`.",
        py::arg("part"), py::arg("tool"), py::arg("grid") = py::none(), py::kw_only(), py::arg("pitch") = py::none(),
        py::arg("kind") = py::none(), py::arg("floor") = py::none(), py::arg("depth_pitch") = py::none(),
        py::arg("exact_fn") = 96.0, py::arg("oracle") = false, py::arg("interval") = false,
        py::arg("tool_library") = py::none());

  m.def("verify", &VerifyPy,
        "Simulates a G-code program (a file, read by the strict reader as dialect `from_dialect` reads it) on a stock "
        "('box:X0,Y0,Z0,X1,Y1,Z1', a mesh file or a saved .exr stock) with the tools given as SPEC or N=SPEC, and with "
        "a part compares the machined surface with it: a dict with machined and deviation (ny, nx) arrays (deviation "
        "= machined - part, mm; NaN where not compared), their statistics, gouges, collisions, per-move loads and the "
        "cycle time — what `gbcam verify` reports.",
        py::arg("program"), py::arg("tools") = std::vector<std::string>{}, py::kw_only(), py::arg("stock"),
        py::arg("part") = PartPtr{}, py::arg("pitch") = 0.0, py::arg("stock_floor") = py::none(),
        py::arg("gouge_tol") = 0.01, py::arg("from_dialect") = "linuxcnc", py::arg("tool_library") = py::none(),
        py::arg("machine") = "generic");

  m.def(
      "tool_spec", [](const std::string& spec, const std::optional<std::string>& library) { return ToolOf(spec, library).Spec(); },
      "The tool a spec (or library name / T number) gives, in the canonical spec form.", py::arg("spec"),
      py::arg("tool_library") = py::none());
}
