#include "pipeline.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include "cam/cycle_time.h"
#include "cam/drop_cutter.h"
#include "cam/inverse_offset.h"
#include "cam/mesh_sampler.h"
#include "drawings_glue.h"
#include "gbuf/base/number_format.h"
#include "gbuf/csg_io.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/image_ops.h"
#include "gbuf/rasterize.h"
#include "gbuf/volume_io.h"
#include "postproc/dialect.h"
#include "postproc/gcode_writer.h"

namespace app {

using gbuf::ErrorCode;
using gbuf::Status;

Progress Progress::ForTerminal() { return Progress(::isatty(2) != 0); }

void Progress::Stage(const std::string& what) {
  if (enabled_) std::fprintf(stderr, "[gbcam] %s ...", what.c_str());
}

void Progress::Done(double seconds) {
  if (enabled_) std::fprintf(stderr, " %.2f s\n", seconds);
}

Status EnsureDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    return {ErrorCode::kFileWrite, "cannot create the output folder: " + ec.message(), {dir}};
  return {};
}

cam::Kinematics KinematicsOf(const postproc::Machine& m) {
  cam::Kinematics k;
  const double rate = std::isfinite(m.rapidMmPerMin) ? m.rapidMmPerMin : 5000;
  for (int i = 0; i < 3; ++i) {
    k.maxRateMmPerMin[i] = rate;
    k.accelMmPerS2[i] = m.accelMmPerS2;
  }
  if (m.accelZMmPerS2 > 0) k.accelMmPerS2[2] = m.accelZMmPerS2;
  k.junctionDeviationMm = m.junctionDeviationMm;
  k.arcToleranceMm = m.arcToleranceMm;
  k.lookahead = m.lookaheadBlocks;
  k.toolChangeS = m.toolChangeS;
  return k;
}

Status ValidateMillJob(const MillJob& j) {
  auto positive = [](double v, const char* what) -> Status {
    if (!std::isfinite(v) || v <= 0)
      return {ErrorCode::kInvalidArgument, std::string(what) + " must be > 0, got " + std::to_string(v)};
    return {};
  };
  GBUF_RETURN_IF_ERROR(positive(j.pitchMm, "--pitch"));
  GBUF_RETURN_IF_ERROR(positive(j.stepoverMm, "--stepover"));
  GBUF_RETURN_IF_ERROR(positive(j.feedMmPerMin, "--feed"));
  GBUF_RETURN_IF_ERROR(positive(j.plungeMmPerMin, "--plunge-feed"));
  GBUF_RETURN_IF_ERROR(positive(j.spindleRpm, "--rpm"));
  GBUF_RETURN_IF_ERROR(positive(j.clearanceMm, "--clearance"));
  if (j.stepoverMm > j.tool.diameterMm)
    return {ErrorCode::kInvalidArgument,
            "--stepover " + std::to_string(j.stepoverMm) + " mm exceeds the tool diameter " +
                std::to_string(j.tool.diameterMm) + " mm: passes would leave uncut ridges"};
  if (j.pitchMm > j.tool.radius())
    return {ErrorCode::kInvalidArgument, "--pitch " + std::to_string(j.pitchMm) +
                                             " mm is coarser than the tool radius; the tool would "
                                             "miss features between samples"};
  if (!std::isfinite(j.stockToLeaveMm) || j.stockToLeaveMm < 0 || j.stockToLeaveMm > 100)
    return {ErrorCode::kInvalidArgument, "--stock-to-leave must be in [0, 100] mm, got " + std::to_string(j.stockToLeaveMm)};
  if (!std::isfinite(j.verifyPitchMm) || j.verifyPitchMm < 0 || (j.verifyPitchMm > 0 && j.verifyPitchMm < 1e-4))
    return {ErrorCode::kInvalidArgument, "--verify-pitch must be >= 0.0001 mm (0: pitch / 2)"};
  if (!std::isfinite(j.stockAboveMm) || j.stockAboveMm < 0)
    return {ErrorCode::kInvalidArgument, "--stock-above must be >= 0 mm"};
  if (!(j.chordTolMm >= 0) || !(j.simplifyTolMm >= 0))
    return {ErrorCode::kInvalidArgument, "tolerances must be >= 0 mm"};
  if (!postproc::FindDialect(j.dialect))
    return {ErrorCode::kInvalidArgument, "unknown dialect '" + j.dialect + "' (" + postproc::DialectList() + ")"};
  return {};
}

std::string ProgramFileName(const std::string& dialect) {
  if (dialect == "linuxcnc") return "program.ngc";
  if (dialect == "marlin") return "program.gcode";
  return "program.nc";
}

Part MakePart(gbuf::Mesh mesh, std::string source) {
  Part p;
  p.source = std::move(source);
  p.format = "built-in";
  p.stats = gbuf::AnalyzeMesh(mesh);
  p.asRead = p.stats;
  p.mesh = std::move(mesh);
  return p;
}

namespace {

std::string LowerExt(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// The placement as an affine map of the part's coordinates (as Place does for meshes), given
// the bounds after the up-axis rotation.
gbuf::Affine3 PlacementTransform(const gbuf::Placement& pl, const gbuf::Bbox3& raw) {
  gbuf::Affine3 up;
  if (pl.up == gbuf::UpAxis::kY) up.A << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // (x, y, z) -> (x, −z, y)
  gbuf::Bbox3 b;
  if (!raw.empty)
    for (int k = 0; k < 8; ++k)
      b.Add(up(Eigen::Vector3d(k & 1 ? raw.max.x() : raw.min.x(), k & 2 ? raw.max.y() : raw.min.y(),
                               k & 4 ? raw.max.z() : raw.min.z())));
  double scale = pl.scale;
  if (pl.fitMm > 0 && !b.empty && b.size().maxCoeff() > 0) scale = pl.fitMm / b.size().maxCoeff();
  gbuf::Affine3 T = gbuf::Affine3::Scale(scale, scale, scale) * up;
  if (pl.toOrigin && !b.empty) T = gbuf::Affine3::Translate(-scale * b.min.x(), -scale * b.min.y(), -scale * b.min.z()) * T;
  return T;
}

gbuf::Expected<Part> LoadCsgPart(const std::string& path, const gbuf::Placement& placement) {
  auto t = gbuf::ReadCsg(path);
  if (!t) return t.status();
  gbuf::CsgTree tree = std::move(t).value();
  const gbuf::Affine3 T = PlacementTransform(placement, gbuf::CsgBounds(tree));
  tree.root.transform = T * tree.root.transform;
  Part p;
  p.source = path;
  p.format = LowerExt(path) == ".csg" ? "openscad-csg" : "csg-toml";
  p.kind = PartKind::kCsg;
  p.stats.bounds = gbuf::CsgBounds(tree);
  if (p.stats.bounds.empty)
    return gbuf::Status(gbuf::ErrorCode::kNoTriangles, "the CSG tree of " + path + " is empty (no solid)");
  p.asRead = p.stats;
  p.csg = std::make_shared<const gbuf::CsgTree>(std::move(tree));
  return p;
}

gbuf::Expected<Part> LoadVolumePart(const std::string& path, const gbuf::Placement& placement, double iso) {
  auto v = gbuf::ReadNrrd(path);
  if (!v) return v.status();
  gbuf::Volume vol = std::move(v).value();
  if (placement.up != gbuf::UpAxis::kZ)
    return gbuf::Status(gbuf::ErrorCode::kUnsupported, path + ": --up y is not supported for volumes (resample the grid Z-up)");
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float x : vol.values) {
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  Part p;
  p.source = path;
  p.format = "nrrd";
  p.kind = PartKind::kVolume;
  if (std::isnan(iso)) {
    iso = 0.5 * (static_cast<double>(lo) + hi);
    p.warnings.push_back("iso-value " + gbuf::FormatFixed(iso, 6) + " (halfway between the smallest and largest sample; --iso sets it)");
  }
  vol.iso = iso;
  // Bounds of the solid: the lattice cells with a sample at or above iso, grown by a cell.
  int i0 = vol.nx, j0 = vol.ny, k0 = vol.nz, i1 = -1, j1 = -1, k1 = -1;
  for (int k = 0; k < vol.nz; ++k)
    for (int j = 0; j < vol.ny; ++j)
      for (int i = 0; i < vol.nx; ++i)
        if (vol.at(i, j, k) >= iso) {
          i0 = std::min(i0, i), i1 = std::max(i1, i);
          j0 = std::min(j0, j), j1 = std::max(j1, j);
          k0 = std::min(k0, k), k1 = std::max(k1, k);
        }
  if (i1 < 0)
    return gbuf::Status(gbuf::ErrorCode::kNoTriangles, path + ": no sample reaches the iso-value " + gbuf::FormatFixed(iso, 6) + " (the solid is empty)");
  gbuf::Bbox3 raw;
  raw.Add(vol.origin + Eigen::Vector3d(std::max(0, i0 - 1) * vol.spacing.x(), std::max(0, j0 - 1) * vol.spacing.y(), std::max(0, k0 - 1) * vol.spacing.z()));
  raw.Add(vol.origin + Eigen::Vector3d(std::min(vol.nx - 1, i1 + 1) * vol.spacing.x(), std::min(vol.ny - 1, j1 + 1) * vol.spacing.y(), std::min(vol.nz - 1, k1 + 1) * vol.spacing.z()));
  const gbuf::Affine3 T = PlacementTransform(placement, raw);
  // Scale and translation only (no rotation for volumes): apply to the lattice.
  vol.origin = T(vol.origin);
  vol.spacing = T.A.diagonal().cwiseProduct(vol.spacing);
  p.stats.bounds.Add(T(raw.min));
  p.stats.bounds.Add(T(raw.max));
  p.asRead = p.stats;
  p.volume = std::make_shared<const gbuf::Volume>(std::move(vol));
  return p;
}

}  // namespace

namespace {
// Sets fn fragments per circle on every curved primitive of a tree, except circles with an
// explicit polygonal $fn (3 to kMaxPolygonalFn), which the part itself is.
void FineTessellation(gbuf::Shape2& s, double fn) {
  if (!(s.fn >= 3 && s.fn <= gbuf::kMaxPolygonalFn)) s.fn = fn;
  for (auto& c : s.children) FineTessellation(c, fn);
}
void FineTessellation(gbuf::CsgNode& n, double fn) {
  if (!(n.fn >= 3 && n.fn <= gbuf::kMaxPolygonalFn)) n.fn = fn;
  FineTessellation(n.shape, fn);
  for (auto& c : n.children) FineTessellation(c, fn);
}

}  // namespace

gbuf::Status MakeExactMesh(const Part& part, double fn, ExactMesh& out) {
  out = ExactMesh{};
  switch (part.kind) {
    case PartKind::kMesh: out.mesh = &part.mesh; return {};
    case PartKind::kCsg: {
      gbuf::CsgTree fine = *part.csg;
      FineTessellation(fine.root, fn);
      auto mesh = gbuf::CsgToMesh(fine);
      if (!mesh) return mesh.status();
      out.owned = std::move(mesh).value();
      out.mesh = &out.owned;
      out.delta = gbuf::CsgTessellationBound(fine);
      return {};
    }
    case PartKind::kVolume: break;
  }
  return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "exact CL needs a mesh or CSG part, not a volume (" + part.source + ")");
}

ToolModel MakeToolModel(const cam::Cutter& tool, const cam::Profile& cut, double lift, double ringDrop,
                        const SamplerFactory& make) {
  ToolModel m;
  std::vector<const cam::ClSampler*> parts;
  auto add = [&](const cam::Profile& prof, double up, bool ring) {
    m.owned.push_back(make(prof, ring));
    if (up != 0) m.owned.push_back(std::make_unique<cam::LiftedSampler>(*m.owned.back(), up));
    parts.push_back(m.owned.back().get());
  };
  add(cut, lift, false);
  double below = cut.radius();
  if (tool.HasShank() && tool.shankRadius() > below) {
    add(cam::Profile::Flat(tool.shankRadius()), tool.fluteLengthMm - ringDrop, true);
    below = tool.shankRadius();
  }
  if (tool.HasHolder() && 0.5 * tool.holderDiameterMm > below)
    add(cam::Profile::Flat(0.5 * tool.holderDiameterMm), tool.reachMm - ringDrop, true);
  m.all = std::make_unique<cam::MaxSampler>(parts);
  return m;
}

SamplerFactory DepthSamplers(const gbuf::Raster<double>& depth, double delta, double floorZ) {
  return [&depth, delta, floorZ](const cam::Profile& p, bool) -> std::unique_ptr<cam::ClSampler> {
    return std::make_unique<cam::DepthBufferSampler>(depth, delta > 0 ? p.Dilate(delta) : p, floorZ);
  };
}

SamplerFactory ExactSamplers(const ExactMesh& em, double floorZ) {
  return [&em, floorZ](const cam::Profile& p, bool ring) -> std::unique_ptr<cam::ClSampler> {
    const double d = em.delta;
    return std::make_unique<cam::MeshSampler>(*em.mesh, d > 0 ? (ring ? p.Dilate(d) : p.Offset(d)) : p, floorZ);
  };
}

gbuf::Expected<Part> LoadPart(const std::string& path, const gbuf::Placement& placement,
                              bool capHoles, double iso) {
  const std::string ext = LowerExt(path);
  if (ext == ".csg" || ext == ".toml") return LoadCsgPart(path, placement);
  if (ext == ".nrrd" || ext == ".nhdr") return LoadVolumePart(path, placement, iso);
  auto f = gbuf::ReadMesh(path);
  if (!f) return f.status();
  Part p;
  p.source = path;
  p.format = f->format;
  p.mesh = gbuf::Place(f->mesh, placement);
  p.stats = gbuf::AnalyzeMesh(p.mesh);
  p.asRead = p.stats;
  p.warnings = f->warnings;
  if (p.stats.boundaryEdges > 0 && capHoles) {
    gbuf::CapReport cap;
    p.mesh = gbuf::CapHoles(p.mesh, &cap);
    const int64_t open = p.stats.boundaryEdges;
    p.stats = gbuf::AnalyzeMesh(p.mesh);
    p.holesCapped = cap.capped;
    p.warnings.push_back("open mesh: " + std::to_string(open) + " boundary edges; " +
                         std::to_string(cap.capped) + " holes capped (a fan from each boundary's centroid) so the tool does not dive through them" +
                         (cap.leftOpen > 0 ? ", " + std::to_string(cap.leftOpen) + " non-manifold boundaries left open" : "") +
                         "; --keep-holes machines the surface as it is");
  } else if (p.stats.boundaryEdges > 0) {
    p.warnings.push_back("open mesh: " + std::to_string(p.stats.boundaryEdges) +
                         " boundary edges (holes), kept (--keep-holes): the tool may dive through them");
  }
  if (p.stats.nonManifoldEdges > 0)
    p.warnings.push_back(std::to_string(p.stats.nonManifoldEdges) + " non-manifold edges");
  return p;
}

bool HasConservativePlane(const Part& part) {
  return part.kind != PartKind::kCsg || gbuf::CsgHasConservativePlane(*part.csg);
}

bool RenderPartInto(const Part& part, const gbuf::Grid& grid, gbuf::GBuffer& out,
                    gbuf::RenderStats* stats, bool conservative) {
  out = gbuf::GBuffer::Empty(grid);
  gbuf::RenderStats st;
  switch (part.kind) {
    case PartKind::kMesh:
      gbuf::RenderMeshInto(part.mesh, out, {}, &st);
      if (conservative) gbuf::RenderConservativeMaxInto(part.mesh, out);
      break;
    case PartKind::kCsg: {
      gbuf::CsgRenderStats cs;
      out = gbuf::RenderCsg(*part.csg, grid, 0, &cs);
      if (conservative) gbuf::RenderCsgConservativeMaxInto(*part.csg, out);
      st.pixels = cs.pixels;
      st.pixelsHit = cs.pixelsHit;
      break;
    }
    case PartKind::kVolume: {
      gbuf::VolumeRenderStats vs;
      out = gbuf::RenderVolume(*part.volume, grid, 0, &vs);
      if (conservative) gbuf::RenderVolumeConservativeMaxInto(*part.volume, out);
      st.pixels = vs.pixels;
      st.pixelsHit = vs.pixelsHit;
      break;
    }
  }
  if (part.kind != PartKind::kMesh) {
    double zlo = INFINITY, zhi = -INFINITY;
    for (double z : out.depth.values())
      if (z != gbuf::kNoHit) {
        zlo = std::min(zlo, z);
        zhi = std::max(zhi, z);
      }
    st.zMin = st.pixelsHit ? zlo : 0;
    st.zMax = st.pixelsHit ? zhi : 0;
  }
  if (stats) *stats = st;
  return !conservative || HasConservativePlane(part);
}

gbuf::GBuffer RenderPart(const Part& part, const gbuf::Grid& grid, gbuf::RenderStats* stats) {
  gbuf::GBuffer b;
  RenderPartInto(part, grid, b, stats, false);
  return b;
}

gbuf::Expected<MillOutcome> RunMill(const MillJob& job, Progress& pr) {
  GBUF_RETURN_IF_ERROR(ValidateMillJob(job));
  GBUF_RETURN_IF_ERROR(EnsureDir(job.outDir));
  MillOutcome out;
  const gbuf::Mesh& mesh = job.part.mesh;
  const gbuf::Bbox3 bb = job.part.stats.bounds;
  const double h = job.pitchMm, R = job.tool.radius() + job.stockToLeaveMm;
  // The CL grid covers the part plus the tool, so samples at the region's border see everything
  // the tool can touch there; pixel corners sit on multiples of h.
  out.grid = gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), h, R + 2 * h);
  GBUF_RETURN_IF_ERROR(out.grid.Validate(int64_t{64} << 20));
  // The verification grid is independent of it: another pitch, and centres offset from every CL
  // sample, so a gouge between the samples the path was built on cannot hide.
  const double hv = job.verifyPitchMm > 0 ? job.verifyPitchMm : h;
  out.verifyGrid = gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), hv, hv);
  out.verifyGrid.x0 += 0.37 * hv;
  out.verifyGrid.y0 += 0.37 * hv;
  GBUF_RETURN_IF_ERROR(out.verifyGrid.Validate(int64_t{64} << 20));
  const std::string dir = job.outDir + "/";
  auto file = [&](const std::string& role, const std::string& name) {
    out.outputs.files[role] = dir + name;
    return dir + name;
  };

  // A CSG part has no conservative max plane yet: its CL is point-sampled, and the report says so.
  const bool exact = job.clMode == ClMode::kExact;
  const bool certified = job.clMode == ClMode::kCertified && HasConservativePlane(job.part);
  out.clCertified = certified || exact;
  out.clModeName = exact ? "exact" : certified ? "certified" : "sampled";
  if (job.clMode == ClMode::kCertified && !certified)
    out.warnings.push_back("CSG part with a polyhedron or imported mesh: no conservative max plane for it, so the CL is point-sampled (as --cl sampled) and may gouge between samples; verification measures it");
  gbuf::GBuffer gb = Timed(out, pr, "gbuffer", "rendering G-buffer " + std::to_string(out.grid.nx) +
                                                   " x " + std::to_string(out.grid.ny) +
                                                   (certified ? " with its conservative max plane" : ""),
                           [&] {
                             gbuf::GBuffer b;
                             RenderPartInto(job.part, out.grid, b, &out.render, certified);
                             return b;
                           });
  // Exact: the part's mesh (a CSG part's at exactFn fragments per circle), the tool held its
  // tessellation bound δ off it.
  ExactMesh em;
  if (exact) {
    const Status ms = Timed(out, pr, "mesh", job.part.kind == PartKind::kCsg ? "meshing the CSG part for exact CL (CGAL)" : "exact CL on the part's mesh",
                            [&] { return MakeExactMesh(job.part, job.exactFn, em); });
    GBUF_RETURN_IF_ERROR(ms);
    if (em.delta > 0)
      out.warnings.push_back("exact CL on the CSG part's mesh at " + gbuf::FormatFixed(job.exactFn, 0) + " fragments per circle (" +
                             std::to_string(em.mesh->triangles.size()) + " triangles): the tool is held its tessellation bound " +
                             gbuf::FormatFixed(em.delta, 4) + " mm off it");
  }

  const double floorZ = bb.min.z();
  const double stockTop = bb.max.z() + job.stockAboveMm;
  const cam::Profile cutProfile = job.tool.profile.Offset(job.stockToLeaveMm);
  // Certified: every cell is a column as high as the surface anywhere above it, and the tool
  // is widened by the cell's half diagonal; the CL of that model is never below exact
  // drop-cutter, and neither is any chord accepted against it. Sampled: the point samples.
  // Exact: drop-cutter and move checks against the mesh itself.
  const double delta = out.grid.h * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm;
  const ToolModel tm = exact ? MakeToolModel(job.tool, cutProfile, 0, em.delta, ExactSamplers(em, floorZ))
                              : MakeToolModel(job.tool, cutProfile, 0, 0, DepthSamplers(certified ? gb.depthHi : gb.depth,
                                                                                       certified ? delta : 0, floorZ));
  const cam::ClSampler& sampler = tm.sampler();

  cam::RasterFinishParams rp;
  rp.xMin = bb.min.x();
  rp.xMax = bb.max.x();
  rp.yMin = bb.min.y();
  rp.yMax = bb.max.y();
  rp.stepoverMm = job.stepoverMm;
  rp.sampling.pitchMm = h;
  rp.sampling.minPitchMm = h / 8;
  rp.sampling.chordTolMm = job.chordTolMm;
  rp.sampling.simplifyTolMm = job.simplifyTolMm;
  rp.safeZ = stockTop + job.clearanceMm;
  rp.feedMmPerMin = job.feedMmPerMin;
  rp.plungeMmPerMin = job.plungeMmPerMin;
  rp.spindleRpm = job.spindleRpm;
  rp.zigzag = job.zigzag;
  rp.toolDescription = job.tool.Spec();
  auto tp = Timed(out, pr, "toolpath", "raster finishing (CL by inverse offset)",
                  [&] { return cam::RasterFinishX(sampler, rp, &out.raster); });
  if (!tp) return tp.status();
  out.stats = tp->Stats(job.machine ? job.machine->rapidMmPerMin : 5000.0);
  out.cycle = cam::PlanCycleTime(*tp, KinematicsOf(job.machine ? *job.machine : *postproc::FindMachine("generic")));

  const postproc::Dialect& dialect = *postproc::FindDialect(job.dialect);
  postproc::PostOptions po;
  if (job.machine) po.machine = &*job.machine;
  po.headerComments = {"gbcam " GBCAM_VERSION " raster finish, " + job.tool.Spec() + ", step-over " +
                           gbuf::FormatFixed(job.stepoverMm, 4) + " mm, stock to leave " +
                           gbuf::FormatFixed(job.stockToLeaveMm, 4) + " mm",
                       "part: " + job.part.source};
  auto prog = Timed(out, pr, "post", "writing " + dialect.name + " G-code" + (job.machine ? " for " + job.machine->name : ""),
                    [&] { return postproc::WriteProgram(*tp, dialect, po); });
  if (!prog) return prog.status();
  const std::string text = prog->Text();
  out.programLines = static_cast<int64_t>(prog->lines.size());
  out.programBytes = static_cast<int64_t>(text.size());
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(file("program", ProgramFileName(dialect.name)), text));

  gbuf::Raster<double> partV;
  gbuf::Raster<double> stock = Timed(out, pr, "verify", "verifying on an independent " + gbuf::FormatFixed(hv, 4) +
                                                        " mm grid (exact sweep)", [&] {
    partV = std::move(RenderPart(job.part, out.verifyGrid).depth);
    gbuf::Raster<double> s = cam::BoxStock(out.verifyGrid, bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), stockTop);
    cam::SweepToolpath(s, *tp, job.tool.profile, {}, &out.sweep);
    return s;
  });
  // Numeric tolerance of "no gouge": the chord tolerance the path was certified to, plus 1 nm of
  // rounding (values of a few hundred mm carry ~1e-13 mm of error per operation). It is a bound
  // in certified mode; in sampled mode the point sampling may gouge more, and the figure says so.
  out.gougeTolMm = job.chordTolMm + 1e-6;
  gbuf::Raster<double> dev;
  const cam::Region region{bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y()};
  out.deviation = cam::MeasureDeviation(stock, partV, region, out.gougeTolMm, &dev);

  // CL against exact drop-cutter at random points: the term verification sees only as a whole.
  // Certified: how far above exact the model keeps the tool (never below: checked). Sampled:
  // how far below exact point sampling puts it (the gouge side).
  // Only a mesh has the triangles exact drop-cutter needs.
  if (job.part.kind == PartKind::kMesh) Timed(out, pr, "oracle", "checking CL against exact drop-cutter", [&] {
    const cam::DropCutterOracle oracle(mesh, cutProfile);
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> ux(bb.min.x(), bb.max.x()), uy(bb.min.y(), bb.max.y());
    std::vector<double> above, below;
    for (int k = 0; k < job.oracleSamples; ++k) {
      const double x = ux(rng), y = uy(rng);
      const double d = sampler.At(x, y) - oracle.At(x, y, floorZ).z;
      above.push_back(std::max(0.0, d));
      below.push_back(std::max(0.0, -d));
    }
    out.oracleSamples = static_cast<int>(above.size());
    auto stat = [](std::vector<double>& v, double& mx, double& p99) {
      if (v.empty()) return;
      std::sort(v.begin(), v.end());
      mx = v.back();
      p99 = v[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(v.size()))) - 1];
    };
    stat(above, out.clAboveMaxMm, out.clAboveP99Mm);
    stat(below, out.clBelowMaxMm, out.clBelowP99Mm);
    return 0;
  });

  Status written = Timed(out, pr, "pictures", "writing pictures", [&]() -> Status {
    GBUF_RETURN_IF_ERROR(gbuf::WriteGBufferExr(gb, file("gbuffer", "gbuffer.exr")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteDepthPng16(gb.depth, bb.min.z(), bb.max.z(), gbuf::kNoHit,
                                               file("depth_png", "depth.png")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(gb.depth, gbuf::kNoHit),
                                           file("part_png", "part.png")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(stock, gbuf::kNoHit),
                                           file("machined_png", "machined.png")));
    const double range = std::max({-out.deviation.maxGougeMm, out.deviation.p95LeftoverMm, 0.005});
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(
        gbuf::WithDeviationLegend(gbuf::ColorizeDeviation(dev, range, &stock, gbuf::kNoHit), range, "deviation mm"),
        file("deviation_png", "deviation.png")));
    out.deviationRangeMm = range;
    GBUF_RETURN_IF_ERROR(gbuf::WritePlaneExr(stock, "stock", file("stock_exr", "stock.exr")));
    return {};
  });
  GBUF_RETURN_IF_ERROR(written);
  GBUF_RETURN_IF_ERROR(WriteMillDrawings(job.part, gb.depth, stock, dev, out.deviationRangeMm, bb.min.z(), *tp, job.outDir, out.outputs, pr));
  out.toolpath = std::move(tp).value();
  file("report", "report.json");
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(out.outputs.files["report"], MillReportJson(job, out)));
  return out;
}

}  // namespace app
