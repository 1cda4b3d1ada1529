#include "jobs/cl_map.h"

#include <algorithm>
#include <cmath>

#include "cam/drop_cutter.h"
#include "gbuf/base/number_format.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::Status;

gbuf::Expected<ClMapResult> ComputeClMap(const ClMapRequest& r) {
  if (!r.part) return Status(ErrorCode::kInvalidArgument, "no part");
  const Part& part = *r.part;
  ClMapResult out;
  out.kind = r.kind;
  const gbuf::Bbox3& bb = part.stats.bounds;
  const cam::Cutter tool = cam::WithReach(r.tool, bb.max.z() - r.floorZ, 5);
  const double hd = r.depthPitchMm > 0 ? r.depthPitchMm : r.grid.h;
  // Depth planes over the CL grid plus a halo of the widest part of the tool, aligned so that CL
  // samples fall on depth pixel centres whenever the depth pitch divides the CL pitch.
  double reachR = tool.radius();
  if (tool.HasShank()) reachR = std::max(reachR, tool.shankRadius());
  if (tool.HasHolder()) reachR = std::max(reachR, 0.5 * tool.holderDiameterMm);
  const int halo = static_cast<int>(std::ceil(reachR / hd)) + 1;
  auto count = [&](int n) { return static_cast<int>(std::ceil((n - 1) * r.grid.h / hd - 1e-9)) + 2 * halo + 1; };
  const gbuf::Grid dg = gbuf::Grid::FromSampleOrigin(r.grid.cx(0) - halo * hd, r.grid.cy(0) - halo * hd, hd, count(r.grid.nx), count(r.grid.ny));

  ExactMesh em;
  gbuf::GBuffer gb;
  cam::ClSource src;
  src.floorZ = r.floorZ;
  src.topZ = bb.max.z();
  const bool conservative = HasConservativePlane(part);
  const bool needPlanes = r.kind != cam::ClKind::kExact || r.interval;
  if (r.kind == cam::ClKind::kExact) {
    GBUF_RETURN_IF_ERROR(MakeExactMesh(part, r.exactFn, em));
    src.mesh = em.mesh;
    src.meshDeltaMm = em.delta;
    out.meshTriangles = static_cast<int64_t>(em.mesh->triangles.size());
    out.meshDeltaMm = em.delta;
  }
  if (needPlanes) {
    GBUF_RETURN_IF_ERROR(dg.Validate(int64_t{256} << 20));
    RenderPartInto(part, dg, gb, nullptr, conservative);
    src.depth = &gb.depth;
    if (conservative) src.depthHi = &gb.depthHi;
  }
  auto tm = cam::MakeToolClModel(src, r.kind, tool, tool.profile);
  if (!tm) return tm.status();
  out.bound = tm->model().bound();
  out.shankRing = tm->shankRing;
  out.holderRing = tm->holderRing;
  // The cutter's map, then the rings.
  if (r.kind == cam::ClKind::kExact) {
    const cam::Profile cut = em.delta > 0 ? tool.profile.Offset(em.delta) : tool.profile;
    if (r.oracle) {
      const cam::DropCutterOracle oracle(*em.mesh, cut);
      out.cl = cam::DropCutterGrid(oracle, r.grid, r.floorZ);
    } else {
      out.cl = cam::InverseOffsetExact(*em.mesh, cut, r.grid, r.floorZ, &out.stats);
    }
  } else {
    out.cl = tm->parts.front()->Map(r.grid);
  }
  for (size_t k = 1; k < tm->parts.size(); ++k) {
    const gbuf::Raster<double> ring = tm->parts[k]->Map(r.grid);
    for (size_t q = 0; q < out.cl.values().size(); ++q)
      if (ring.values()[q] > out.cl.values()[q]) {
        out.cl.values()[q] = ring.values()[q];
        ++out.ringRaised;
      }
  }
  if (r.interval) {
    // Where exact drop-cutter on the part lies, per sample. Exact: the rounding bound (a CSG
    // mesh's model stands up to 2δ above it). Certified and sampled: between the point samples'
    // CL (never above exact) and the conservative plane's (never below).
    out.lo = out.cl.Clone();
    out.hi = out.cl.Clone();
    if (r.kind == cam::ClKind::kExact) {
      for (double& v : out.lo.values()) v = std::max(r.floorZ, v - out.bound.aboveMm);
      for (double& v : out.hi.values()) v += out.bound.belowMm;
    } else {
      if (!conservative)
        return Status(ErrorCode::kInvalidArgument, "the interval needs a conservative max plane: meshes, volumes and CSG trees without polyhedra have one, this part has none");
      auto lo = cam::MakeToolClModel(src, cam::ClKind::kSampled, tool, tool.profile);
      auto hi = cam::MakeToolClModel(src, cam::ClKind::kCertified, tool, tool.profile);
      if (!lo) return lo.status();
      if (!hi) return hi.status();
      out.lo = lo->model().Map(r.grid);
      out.hi = hi->model().Map(r.grid);
    }
  }
  return out;
}

}  // namespace jobs
