#include "jobs/part.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>

#include "cam/drop_cutter.h"
#include "gbuf/base/number_format.h"
#include "gbuf/csg_io.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/mesh_io.h"
#include "gbuf/volume_io.h"

namespace jobs {

const char* PartKindName(PartKind k) {
  switch (k) {
    case PartKind::kMesh: return "mesh";
    case PartKind::kCsg: return "csg";
    case PartKind::kVolume: return "volume";
  }
  return "?";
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
  return MakeCsgPart(std::move(t).value(), placement, path, LowerExt(path) == ".csg" ? "openscad-csg" : "csg-toml");
}

gbuf::Expected<Part> LoadVolumePart(const std::string& path, const gbuf::Placement& placement, double iso) {
  auto v = gbuf::ReadNrrd(path);
  if (!v) return v.status();
  return MakeVolumePart(std::move(v).value(), placement, iso, path);
}

}  // namespace

gbuf::Expected<Part> MakeCsgPart(gbuf::CsgTree tree, const gbuf::Placement& placement, std::string source,
                                 std::string format) {
  const gbuf::Affine3 T = PlacementTransform(placement, gbuf::CsgBounds(tree));
  tree.root.transform = T * tree.root.transform;
  Part p;
  p.source = std::move(source);
  p.format = std::move(format);
  p.kind = PartKind::kCsg;
  p.stats.bounds = gbuf::CsgBounds(tree);
  if (p.stats.bounds.empty)
    return gbuf::Status(gbuf::ErrorCode::kNoTriangles, "the CSG tree of " + p.source + " is empty (no solid)");
  p.asRead = p.stats;
  p.csg = std::make_shared<const gbuf::CsgTree>(std::move(tree));
  return p;
}

gbuf::Expected<Part> MakeVolumePart(gbuf::Volume vol, const gbuf::Placement& placement, double iso,
                                    const std::string& path) {
  if (!gbuf::ValidLattice(vol))
    return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, path + ": the volume has no samples or not nx·ny·nz of them");
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(vol.origin[a]) || !std::isfinite(vol.spacing[a]))
      return gbuf::Status(gbuf::ErrorCode::kNonFinite, path + ": the volume's origin or spacing is not finite");
    if (!(vol.spacing[a] > 0))
      return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, path + ": the volume's spacing must be > 0 mm on every axis");
  }
  for (size_t k = 0; k < vol.values.size(); ++k)
    if (!std::isfinite(vol.values[k]))
      return gbuf::Status(gbuf::ErrorCode::kNonFinite, path + ": volume sample " + std::to_string(k) + " is not finite");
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

namespace {
// Mesh statistics of p.mesh (as read: asRead), then its holes capped unless capHoles is false,
// with a warning either way (LoadPart's rule for every mesh part).
void AnalyzeAndCap(Part& p, bool capHoles);
}  // namespace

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
  p.warnings = f->warnings;
  AnalyzeAndCap(p, capHoles);
  return p;
}

gbuf::Expected<Part> MakeMeshPart(gbuf::Mesh mesh, const gbuf::Placement& placement, bool capHoles,
                                  std::string source) {
  if (mesh.triangles.empty())
    return gbuf::Status(gbuf::ErrorCode::kNoTriangles, source + ": the mesh has no triangles");
  for (size_t v = 0; v < mesh.vertices.size(); ++v)
    if (!mesh.vertices[v].allFinite())
      return gbuf::Status(gbuf::ErrorCode::kNonFinite, source + ": vertex " + std::to_string(v) + " is not finite");
  const int64_t nv = static_cast<int64_t>(mesh.vertices.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int32_t k : mesh.triangles[t])
      if (k < 0 || k >= nv)
        return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, source + ": triangle " + std::to_string(t) + " names vertex " +
                                                                   std::to_string(k) + ", outside [0, " + std::to_string(nv) + ")");
  Part p;
  p.source = std::move(source);
  p.format = "arrays";
  p.mesh = gbuf::Place(mesh, placement);
  AnalyzeAndCap(p, capHoles);
  return p;
}

namespace {

void AnalyzeAndCap(Part& p, bool capHoles) {
  p.stats = gbuf::AnalyzeMesh(p.mesh);
  p.asRead = p.stats;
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
}

}  // namespace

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

gbuf::GBuffer RenderPartRows(const Part& part, const gbuf::Grid& whole, int row0, int rows) {
  if (part.kind == PartKind::kMesh) return gbuf::RenderMeshRows(part.mesh, whole, row0, rows);
  return RenderPart(part, whole.Sub(0, row0, whole.nx, rows));
}

struct PartTopProbe::Index {
  cam::TriangleBins bins;
};

PartTopProbe::PartTopProbe(const Part& part) : part_(part) {
  if (part.kind == PartKind::kMesh) {
    index_ = std::make_unique<Index>();
    index_->bins.Build(part.mesh, 1.0, 1024);
  }
}

PartTopProbe::~PartTopProbe() = default;

double PartTopProbe::At(double x, double y) const {
  switch (part_.kind) {
    case PartKind::kMesh: {
      const cam::TriangleBins& b = index_->bins;
      if (b.empty() || !b.Meets(x, y, x, y, 0)) return gbuf::kNoHit;
      int i0, i1, j0, j1;
      b.Range(x, y, x, y, 0, i0, i1, j0, j1);
      double top = gbuf::kNoHit;
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const size_t cell = b.Index(i, j);
          for (int32_t k = b.start[cell]; k < b.start[cell + 1]; ++k) {
            const int32_t t = b.items[static_cast<size_t>(k)];
            const Eigen::Vector3d &A = part_.mesh.v(t, 0), &B = part_.mesh.v(t, 1), &C = part_.mesh.v(t, 2);
            if (!cam::InsideTriangleXY(x, y, A, B, C)) continue;
            const Eigen::Vector3d n = (B - A).cross(C - A);
            if (n.z() == 0) {
              top = std::max({top, A.z(), B.z(), C.z()});  // edge-on: its top edge
              continue;
            }
            const double z = A.z() - (n.x() * (x - A.x()) + n.y() * (y - A.y())) / n.z();
            top = std::max(top, std::clamp(z, std::min({A.z(), B.z(), C.z()}), std::max({A.z(), B.z(), C.z()})));
          }
        }
      return top;
    }
    case PartKind::kCsg: {
      double top = gbuf::kNoHit;
      for (const auto& iv : gbuf::CsgIntervalsAt(*part_.csg, x, y)) top = std::max(top, iv.second);
      return top;
    }
    case PartKind::kVolume:
      return RenderPart(part_, gbuf::Grid::FromSampleOrigin(x, y, 1e-3, 1, 1)).depth.at(0, 0);
  }
  return gbuf::kNoHit;
}

}  // namespace jobs
