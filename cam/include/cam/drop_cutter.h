// Exact drop-cutter: the highest tool-tip height at one XY point where the tool touches the mesh.
//
// Per triangle, the tip height is the maximum of  z(q) − t(|q − p|)  over the triangle — a concave
// function on a convex set — taken at a facet contact (the tool's tangent point for the plane's
// slope, when it falls inside the triangle) or on the boundary (edges, whose end points are the
// vertex contacts). This is the reference every fast inverse offset is tested against; it costs
// O(triangles near p) per point and is slow by design.
//
// Thread safety: a DropCutterOracle is immutable after construction; At() may run concurrently.
#pragma once

#include <cstdint>
#include <vector>

#include "cam/cutter.h"
#include "gbuf/mesh.h"
#include "gbuf/raster.h"

namespace cam {

enum class ContactKind { kNone, kFacet, kEdge, kVertex };

struct DropResult {
  double z;  // tip height; the floor when nothing is touched
  ContactKind contact = ContactKind::kNone;
  int32_t triangle = -1;
};

// Point (x, y) inside or on the XY projection of triangle abc (either winding). Each edge's
// orientation is computed from its end points in a fixed (lexicographic) order, so a point on an
// edge shared by two triangles gets exactly opposite signs from both: the test is watertight.
bool InsideTriangleXY(double x, double y, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c);

// The tip height against one triangle (−∞ when out of reach).
DropResult DropOnTriangle(const Profile& prof, double px, double py, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// Holds a reference to the mesh: the mesh must outlive the oracle.
class DropCutterOracle {
 public:
  DropCutterOracle(const gbuf::Mesh& mesh, Profile profile);

  // Tip height at (x, y): max(floorZ, every triangle's contact).
  DropResult At(double x, double y, double floorZ) const;

  const Profile& profile() const { return prof_; }

 private:
  const gbuf::Mesh& mesh_;
  Profile prof_;
  // Uniform bins of triangle XY bounding boxes.
  double bx0_ = 0, by0_ = 0, cell_ = 1;
  int nbx_ = 0, nby_ = 0;
  std::vector<int32_t> start_, items_;
};

// Exact CL at every pixel centre of `grid` (rows in parallel).
gbuf::Raster<double> DropCutterGrid(const DropCutterOracle& oracle, const gbuf::Grid& grid,
                                    double floorZ);

}  // namespace cam
