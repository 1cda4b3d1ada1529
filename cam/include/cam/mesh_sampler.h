// Exact CL against a triangle mesh at any point, and an exact gouge check of any straight move:
// the ClSampler for paths that must be both gouge-free and tight (rest machining, fine
// finishing), where the certified depth-buffer model stands h·(½ + √½) off steep faces.
//
// At(x, y): exact drop-cutter (DropOnTriangle) over the triangles in reach, binned in cells of
// half the tool radius and pruned by zmax − t(distance to the triangle's box) ≤ best.
//
// ChordGouge(a, b): the deepest the tool cuts into the mesh anywhere along the move a → b, as
// the vertical depth of the part above the swept tool's lower envelope. It equals
//   max over s ∈ [0, 1] of  Drop(c(s)) − z(s),   c(s) = a + s (b − a),
// because max_q [z(q) − min_s (z(s) + t(|q − c(s)|))] = max_s max_q [z(q) − t(|q − c(s)|)] − z(s).
// Per triangle T, Drop_T(p) = max over q ∈ T of z(q) − t(|q − p|) is concave in p on its domain
// (t(|·|) is convex for every convex profile, and a partial maximum of a jointly concave function
// over a convex set is concave), so along the move Drop_T(c(s)) − z(s) is concave in s on the
// interval where T is in reach: one maximum, found by golden section with the concave upper
// bound of its bracket (secant extrapolation) as the stopping rule and for pruning against the
// deepest gouge found so far. Reach intervals are exact (the line against T grown by R: the
// triangle, its edges' strips and its vertices' discs). The result is exact up to the stopping
// tolerance kGougeTolMm (below the true value by at most that), except where the deepest point
// is the tool's rim at the very end of a triangle's reach and rounding puts that end out of
// reach: then the search closes in on it to a nanometre of the move, √(2R·1e-9) ≈ 1e-4 mm in
// depth. Nothing between samples is missed (no sampling along the move).
//
// The mesh is held by reference and must outlive the sampler. Thread safety: immutable after
// construction; At and ChordGouge may run concurrently.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "cam/cutter.h"
#include "cam/drop_cutter.h"
#include "cam/inverse_offset.h"
#include "gbuf/mesh.h"

namespace cam {

class MeshSampler final : public ClSampler {
 public:
  static constexpr double kGougeTolMm = 1e-7;

  MeshSampler(const gbuf::Mesh& mesh, Profile prof, double floorZ);
  double At(double x, double y) const override;
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  // The same decision as ChordGouge(a, b) <= tol, stopped as soon as it is known: a triangle is
  // cleared once the concave bound of its cut is under tol, and the move fails at the first
  // position found cutting deeper than tol.
  bool ChordWithin(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tolMm) const override;

  const Profile& profile() const { return prof_; }
  double floorZ() const { return floor_; }
  const gbuf::Mesh& mesh() const { return mesh_; }

 private:
  struct Tri {
    Eigen::Vector3d a, b, c;
    double x0, y0, x1, y1, zmax;
  };
  // max over s of Drop_T(c(s)) − z(s) for one triangle, or `best` when it cannot beat it.
  double TriangleGouge(const Tri& t, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double best) const;
  // Whether the cut of one triangle along a → b exceeds tol (the same search, stopped early).
  bool TriangleExceeds(const Tri& t, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol) const;
  // Triangles whose bound zmax − t(box distance) − lowest chord height exceeds `over`, highest
  // bound first (thread-local storage).
  std::vector<std::pair<double, int32_t>>& Candidates(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double over) const;

  const gbuf::Mesh& mesh_;
  Profile prof_;
  double floor_;
  std::vector<Tri> tris_;
  TriangleBins bins_;  // cells of R/2, each cell's triangles by decreasing zmax
};

}  // namespace cam
