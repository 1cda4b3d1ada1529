#include "cam/cl_model.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "cam/exact_offset.h"
#include "cam/mesh_sampler.h"
#include "gbuf/base/number_format.h"
#include "gbuf/rasterize.h"

namespace cam {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// NaN outside the mask (what contouring counts as below every level).
void MaskOut(gbuf::Raster<double>& r, const gbuf::Mask* where) {
  if (!where) return;
  const double nan = std::nan("");
  for (size_t k = 0; k < r.values().size(); ++k)
    if (!where->values()[k]) r.values()[k] = nan;
}

int Rank(ClKind k) {  // weakest last
  switch (k) {
    case ClKind::kExact: return 0;
    case ClKind::kCertified: return 1;
    case ClKind::kSampled: return 2;
  }
  return 2;
}

}  // namespace

const char* ClKindName(ClKind k) {
  switch (k) {
    case ClKind::kExact: return "exact";
    case ClKind::kCertified: return "certified";
    case ClKind::kSampled: return "sampled";
  }
  return "?";
}

gbuf::Expected<ClKind> ParseClKind(std::string_view s) {
  for (ClKind k : {ClKind::kExact, ClKind::kCertified, ClKind::kSampled})
    if (s == ClKindName(k)) return k;
  return Status(ErrorCode::kInvalidArgument,
                "CL kind must be exact, certified or sampled, got '" + std::string(s) + "'");
}

gbuf::Raster<double> ClModel::Map(const gbuf::Grid& grid, const gbuf::Mask* where) const {
  gbuf::Raster<double> out(grid, std::nan(""));
  tbb::parallel_for(0, grid.ny, [&](int j) {
    double* row = out.row(j);
    for (int i = 0; i < grid.nx; ++i)
      if (!where || where->at(i, j)) row[i] = At(grid.cx(i), grid.cy(j));
  });
  return out;
}

gbuf::Raster<double> ClModel::MapWindow(const gbuf::Grid& grid, const GridWindow& win) const {
  gbuf::Raster<double> out(grid.Sub(win.i0, win.j0, win.nx, win.ny), std::nan(""));
  tbb::parallel_for(0, win.ny, [&](int j) {
    double* row = out.row(j);
    for (int i = 0; i < win.nx; ++i) row[i] = At(grid.cx(win.i0 + i), grid.cy(win.j0 + j));
  });
  return out;
}

// ---- exact ----

MeshClModel::MeshClModel(const gbuf::Mesh& mesh, Profile prof, double floorZ, double deltaMm)
    : mesh_(mesh), prof_(std::move(prof)), floor_(floorZ), delta_(deltaMm),
      sampler_(std::make_unique<MeshSampler>(mesh_, prof_, floor_)) {}

MeshClModel::~MeshClModel() = default;

double MeshClModel::At(double x, double y) const { return sampler_->At(x, y); }

double MeshClModel::ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  return sampler_->ChordGouge(a, b);
}

gbuf::Raster<double> MeshClModel::Map(const gbuf::Grid& grid, const gbuf::Mask* where) const {
  gbuf::Raster<double> out = InverseOffsetExact(mesh_, prof_, grid, floor_);
  MaskOut(out, where);
  return out;
}

gbuf::Raster<double> MeshClModel::MapWindow(const gbuf::Grid& grid, const GridWindow& win) const {
  return InverseOffsetExactWindow(mesh_, prof_, grid, win, floor_);
}

ClBound MeshClModel::bound() const {
  const double e = ExactOffsetRoundingBound(mesh_, prof_);
  ClBound b;
  b.belowMm = e;
  if (delta_ > 0) {
    b.aboveMm = 2 * delta_ + e;
    b.what = "exact drop-cutter on the part's mesh, the tool held its tessellation bound " + gbuf::FormatFixed(delta_, 4) +
             " mm off it: never below the part's exact CL, at most 2x that above";
  } else {
    b.aboveMm = e;
    b.what = "exact drop-cutter on the mesh (rounding only)";
  }
  return b;
}

// ---- certified / sampled ----

DepthClModel::DepthClModel(const gbuf::Raster<double>& depth, const Profile& prof, double floorZ, ClKind kind,
                           double widenMm)
    : depth_(depth), prof_(widenMm > 0 ? prof.Dilate(widenMm) : prof), floor_(floorZ), kind_(kind), widen_(widenMm) {}

double DepthClModel::At(double x, double y) const { return ClBruteForceAt(depth_, prof_, x, y, floor_); }

double DepthClModel::ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  return ChordGougeOnDepth(depth_, prof_, a, b);
}

gbuf::Raster<double> DepthClModel::Map(const gbuf::Grid& grid, const gbuf::Mask* where) const {
  const gbuf::Grid& dg = depth_.grid();
  gbuf::Raster<double> out;
  auto aligned = InverseOffsetBruteForce(depth_, prof_, grid, floor_);
  if (aligned) {
    out = std::move(aligned).value();
  } else {
    (void)dg;
    out = InverseOffsetBruteForceAnyGrid(depth_, prof_, grid, floor_);
  }
  MaskOut(out, where);
  return out;
}

ClBound DepthClModel::bound() const {
  ClBound b;
  const double h = depth_.grid().h;
  if (kind_ == ClKind::kCertified) {
    b.belowMm = 0;
    b.aboveMm = kInf;
    b.what = "conservative depth plane at " + gbuf::FormatFixed(h, 4) +
             " mm with the tool widened by " + gbuf::FormatFixed(widen_, 4) +
             " mm: never below exact drop-cutter; above it by up to that widening horizontally (its slope times that vertically)";
  } else {
    b.belowMm = kInf;
    b.aboveMm = 0;
    b.what = "point samples of the depth at " + gbuf::FormatFixed(h, 4) +
             " mm: never above exact drop-cutter; below it between samples by an amount nothing bounds";
  }
  return b;
}

// ---- composites ----

double LiftedClModel::ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  const Eigen::Vector3d up(0, 0, lift_);
  return base_.ChordGouge(a + up, b + up);
}

gbuf::Raster<double> LiftedClModel::Map(const gbuf::Grid& grid, const gbuf::Mask* where) const {
  gbuf::Raster<double> m = base_.Map(grid, where);
  for (double& v : m.values()) v -= lift_;  // NaN stays NaN
  return m;
}

gbuf::Raster<double> LiftedClModel::MapWindow(const gbuf::Grid& grid, const GridWindow& win) const {
  gbuf::Raster<double> m = base_.MapWindow(grid, win);
  for (double& v : m.values()) v -= lift_;  // as Map
  return m;
}

double MaxClModel::At(double x, double y) const {
  double z = -kInf;
  for (const ClModel* s : parts_) z = std::max(z, s->At(x, y));
  return z;
}

double MaxClModel::ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  double g = 0;
  for (const ClModel* s : parts_) g = std::max(g, s->ChordGouge(a, b));
  return g;
}

gbuf::Raster<double> MaxClModel::Map(const gbuf::Grid& grid, const gbuf::Mask* where) const {
  gbuf::Raster<double> out;
  for (const ClModel* s : parts_) {
    gbuf::Raster<double> m = s->Map(grid, where);
    if (out.empty()) {
      out = std::move(m);
      continue;
    }
    for (size_t k = 0; k < out.values().size(); ++k) out.values()[k] = std::max(out.values()[k], m.values()[k]);
  }
  return out;
}

gbuf::Raster<double> MaxClModel::MapWindow(const gbuf::Grid& grid, const GridWindow& win) const {
  gbuf::Raster<double> out;
  for (const ClModel* s : parts_) {
    gbuf::Raster<double> m = s->MapWindow(grid, win);
    if (out.empty()) {
      out = std::move(m);
      continue;
    }
    for (size_t k = 0; k < out.values().size(); ++k) out.values()[k] = std::max(out.values()[k], m.values()[k]);
  }
  return out;
}

ClKind MaxClModel::kind() const {
  ClKind k = ClKind::kExact;
  for (const ClModel* s : parts_)
    if (Rank(s->kind()) > Rank(k)) k = s->kind();
  return k;
}

ClBound MaxClModel::bound() const {
  ClBound b;
  for (const ClModel* s : parts_) {
    const ClBound p = s->bound();
    b.belowMm = std::max(b.belowMm, p.belowMm);
    b.aboveMm = std::max(b.aboveMm, p.aboveMm);
    if (b.what.empty()) b.what = p.what;  // the cutter's (the first part) describes the model
  }
  return b;
}

std::vector<ClKind> ClKindsOf(const ClSource& src) {
  std::vector<ClKind> k;
  if (src.mesh) k.push_back(ClKind::kExact);
  if (src.depthHi) k.push_back(ClKind::kCertified);
  if (src.depth) k.push_back(ClKind::kSampled);
  return k;
}

gbuf::Expected<ToolClModel> MakeToolClModel(const ClSource& src, ClKind kind, const Cutter& tool, const Profile& cut,
                                            double raiseMm) {
  if (kind == ClKind::kExact && !src.mesh)
    return Status(ErrorCode::kInvalidArgument, "exact CL needs a mesh of the part (a mesh part, or a CSG part meshed); this part has none (a volume: use certified)");
  if (kind == ClKind::kCertified && !src.depthHi)
    return Status(ErrorCode::kInvalidArgument, "certified CL needs the part's conservative depth plane; this part has none (a CSG tree with a polyhedron: use exact)");
  if (kind == ClKind::kSampled && !src.depth)
    return Status(ErrorCode::kInvalidArgument, "sampled CL needs the part's depth plane");
  for (double v : {raiseMm, src.floorZ, src.meshDeltaMm})
    if (!std::isfinite(v)) return Status(ErrorCode::kNonFinite, "CL model parameters are not finite");
  ToolClModel m;
  // One part of the tool: the profile kept `lift` lower (< 0: higher) than its own model; rings
  // widened like the cutter (certified: the cell's half diagonal; exact on a CSG mesh: a disc of
  // δ, with the ring lifted by δ less so it keeps δ off the mesh vertically too).
  const double delta = kind == ClKind::kExact ? src.meshDeltaMm : 0;
  auto make = [&](const Profile& p, bool ring) -> std::unique_ptr<ClModel> {
    switch (kind) {
      case ClKind::kExact:
        return std::make_unique<MeshClModel>(*src.mesh, delta > 0 ? (ring ? p.Dilate(delta) : p.Offset(delta)) : p,
                                             src.floorZ, delta);
      case ClKind::kCertified: {
        const double widen = src.depthHi->grid().h * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm;
        return std::make_unique<DepthClModel>(*src.depthHi, p, src.floorZ, kind, widen);
      }
      case ClKind::kSampled:
        return std::make_unique<DepthClModel>(*src.depth, p, src.floorZ, kind, 0);
    }
    return nullptr;
  };
  std::vector<const ClModel*> parts;
  auto add = [&](const Profile& p, double lift, bool ring) {
    m.owned.push_back(make(p, ring));
    if (lift != 0) m.owned.push_back(std::make_unique<LiftedClModel>(*m.owned.back(), lift));
    parts.push_back(m.owned.back().get());
  };
  add(cut, -raiseMm, false);
  double below = cut.radius();
  // A ring lifted by L holds the tip at most topZ − L: below the floor (where the cutter's own
  // model never goes) when L exceeds the part's height.
  const double height = src.topZ - src.floorZ;
  auto binds = [&](double lift) { return !(lift - delta > height); };
  if (tool.HasShank() && tool.shankRadius() > below) {
    if (binds(tool.fluteLengthMm)) {
      add(Profile::Flat(tool.shankRadius()), tool.fluteLengthMm - delta, true);
      m.shankRing = true;
    }
    below = tool.shankRadius();
  }
  if (tool.HasHolder() && 0.5 * tool.holderDiameterMm > below && binds(tool.reachMm)) {
    add(Profile::Flat(0.5 * tool.holderDiameterMm), tool.reachMm - delta, true);
    m.holderRing = true;
  }
  m.parts = parts;
  m.all = std::make_unique<MaxClModel>(parts);
  return m;
}

}  // namespace cam
