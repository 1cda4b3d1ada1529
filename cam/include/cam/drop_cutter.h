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
  double cx = 0, cy = 0;  // DropOnTriangle: where on the triangle the tool touches (XY)
};

// Point (x, y) inside or on the XY projection of triangle abc (either winding). Each edge's
// orientation is computed from its end points in a fixed (lexicographic) order, so a point on an
// edge shared by two triangles gets exactly opposite signs from both: the test is watertight.
bool InsideTriangleXY(double x, double y, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c);

// The tip height against one triangle (−∞ when out of reach).
DropResult DropOnTriangle(const Profile& prof, double px, double py, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// Uniform bins of the triangles' XY bounding boxes (CSR: the triangles of cell c are
// items[start[c] .. start[c + 1])), the spatial index of the oracle and of MeshSampler.
struct TriangleBins {
  double x0 = 0, y0 = 0, cell = 1;
  int nx = 0, ny = 0;
  std::vector<int32_t> start, items;
  // Cells of cellSize, or coarser so that no axis has more than maxCells.
  void Build(const gbuf::Mesh& mesh, double cellSize, int maxCells);
  bool empty() const { return nx == 0; }
  // False when the box [bx0, bx1] × [by0, by1] grown by r lies beyond the bins (or is NaN).
  bool Meets(double bx0, double by0, double bx1, double by1, double r) const {
    return bx1 + r >= x0 && by1 + r >= y0 && bx0 - r <= x0 + nx * cell && by0 - r <= y0 + ny * cell;
  }
  // The cells meeting that box: [i0, i1] × [j0, j1].
  void Range(double bx0, double by0, double bx1, double by1, double r, int& i0, int& i1, int& j0, int& j1) const;
  size_t Index(int i, int j) const { return static_cast<size_t>(j) * static_cast<size_t>(nx) + static_cast<size_t>(i); }
};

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
  TriangleBins bins_;
};

// Exact CL at every pixel centre of `grid` (rows in parallel).
gbuf::Raster<double> DropCutterGrid(const DropCutterOracle& oracle, const gbuf::Grid& grid,
                                    double floorZ);

}  // namespace cam
