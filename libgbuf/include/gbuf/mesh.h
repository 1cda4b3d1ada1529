// Mesh: a triangle soup with shared vertices, in mm, as flat arrays (the form meshes take across
// module boundaries; no OpenMesh or CGAL type appears here).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross()

namespace gbuf {

struct Bbox3 {
  Eigen::Vector3d min{0, 0, 0}, max{0, 0, 0};
  bool empty = true;

  void Add(const Eigen::Vector3d& p) {
    if (empty) {
      min = max = p;
      empty = false;
    } else {
      min = min.cwiseMin(p);
      max = max.cwiseMax(p);
    }
  }
  Eigen::Vector3d size() const { return empty ? Eigen::Vector3d::Zero() : Eigen::Vector3d(max - min); }
  double diagonal() const { return size().norm(); }
};

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int32_t, 3>> triangles;

  Bbox3 Bounds() const;
  const Eigen::Vector3d& v(int t, int k) const { return vertices[triangles[t][k]]; }
};

// Topology and quality figures a CAM engineer wants before trusting a mesh.
struct MeshStats {
  int64_t triangles = 0;
  int64_t vertices = 0;          // after welding exactly equal coordinates
  int64_t degenerateTriangles = 0;  // area at roundoff level relative to the longest edge
  int64_t boundaryEdges = 0;     // edges with one incident triangle (= boundary half-edges)
  int64_t nonManifoldEdges = 0;  // edges with three or more incident triangles
  int64_t inconsistentEdges = 0; // edges whose two triangles traverse it the same way
  Bbox3 bounds;
  bool closed() const { return boundaryEdges == 0 && nonManifoldEdges == 0; }
};

// Welds vertices with exactly equal coordinates and counts edges. O(n log n).
MeshStats AnalyzeMesh(const Mesh& m);

// A copy of `m` whose vertices with bit-identical coordinates are merged (STL soups).
Mesh WeldExact(const Mesh& m);

// Closes every hole of an open mesh (a loop of boundary edges) with a fan of triangles from the
// loop's centroid, on the exactly welded mesh, wound to match the triangles around it, so a tool
// dropped from above bridges the hole instead of diving through it. Loops that do not close
// (non-manifold boundaries) are left as they are and counted.
struct CapReport {
  int capped = 0, leftOpen = 0;
};
Mesh CapHoles(const Mesh& m, CapReport* report = nullptr);

// Placement of a part on the machine.
enum class UpAxis { kZ, kY };  // kY: the file is Y-up (the Stanford bunny); rotate +Y to +Z

struct Placement {
  UpAxis up = UpAxis::kZ;
  double scale = 1.0;     // applied after the up-axis rotation
  double fitMm = 0.0;     // > 0: scale uniformly so the largest bbox extent is this many mm
  bool toOrigin = false;  // translate so the bbox min corner is at (0, 0, 0)
};

Mesh Place(const Mesh& m, const Placement& p);
Mesh Translated(const Mesh& m, const Eigen::Vector3d& d);

// The area of triangle t is at roundoff level relative to its longest edge.
bool IsDegenerate(const Mesh& m, int t);

}  // namespace gbuf
