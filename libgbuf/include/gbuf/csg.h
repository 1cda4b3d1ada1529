// CSG parts: a tree of exact primitives under affine transforms, combined by union, difference
// and intersection, rendered straight into a G-buffer (no boundary evaluation, no mesh).
//
// Rendering (RenderCsg): the world ray through each pixel centre runs along −Z, parametrised by
// world z. Every primitive gives the z intervals where the ray is inside it, computed in the
// primitive's own frame (the world ray mapped by the inverse transform is a general line, so a
// rotated cylinder is still exact); the tree combines interval lists by the boolean operators.
// The top depth is the upper end of the highest interval; its normal is the gradient of the
// primitive that bounds it there (flipped for a subtracted operand), its `face` plane the
// primitive's id.
//
// Coplanar and coincident faces. Booleans are regularized with a tolerance eps (CsgTree::eps,
// by default 1e-9 × (1 + the part's largest |coordinate|)): every primitive, positive operand or
// subtracted, is grown by eps, so coincident faces overlap instead of leaving a crack (a union of
// boxes sharing a face), a skin (a pocket cut flush with the top) or a wall one sample wide (two
// cutters sharing a face, a slot flush with a side); after each boolean, intervals and gaps
// thinner than 4·eps along the ray are removed. A 1-ulp jitter of the inputs moves faces by far
// less than eps, so the answer is the same. The price: every face sits up to eps off its nominal
// place (eps / |n_z| along the ray), and a sample exactly on a cutter's wall belongs to the cutter.
// Polyhedra are not grown (their triangles are rendered with the rasterizer's watertight rule).
//
// Circles: exact, whatever their $fn (the mesh path honours it), except that a circle, 2-D or a
// cylinder's, with an explicit $fn of 3 to kMaxPolygonalFn is the polygon OpenSCAD makes of it:
// there the polygon is the design (a hexagonal nut trap), not an approximation.
//
// The tree is built by the readers (csg_io.h: OpenSCAD .csg and TOML) or in code.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gbuf/base/source_loc.h"
#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"
#include "gbuf/view_rays.h"

namespace gbuf {

constexpr double kMaxPolygonalFn = 8;

// x' = A x + b.
struct Affine3 {
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  Affine3 operator*(const Affine3& o) const { return {A * o.A, A * o.b + b}; }
  Eigen::Vector3d operator()(const Eigen::Vector3d& p) const { return A * p + b; }
  Affine3 Inverse() const;
  static Affine3 Translate(double x, double y, double z);
  static Affine3 Scale(double x, double y, double z);
  static Affine3 RotateDeg(double ax, double ay, double az);  // OpenSCAD rotate([ax, ay, az])
};

// ---- 2-D shapes (children of extrusions), in the extrusion's own XY plane. ----
struct Shape2 {
  enum class Kind { kPolygon, kCircle, kUnion, kDifference, kIntersection };
  Kind kind = Kind::kPolygon;
  // kPolygon: closed loops, filled by the even-odd rule (OpenSCAD polygon(points, paths)).
  // square(size, center) is a kPolygon with one loop.
  std::vector<std::vector<Eigen::Vector2d>> loops;
  double r = 0;  // kCircle: radius, centred at the origin of its frame
  // 2-D affine frame of this node (circle centre, ellipses from scale): p' = A p + b.
  Eigen::Matrix2d A = Eigen::Matrix2d::Identity();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  std::vector<Shape2> children;  // booleans: the first minus / intersected with the rest
  // Tessellation of circles for meshes (OpenSCAD's $fn, $fa, $fs at this node).
  double fn = 0, fa = 12, fs = 2;
};

// ---- 3-D nodes. ----
struct CsgNode {
  enum class Kind {
    kBox,            // [0, size] (center: [−size/2, size/2])
    kSphere,         // radius r at the origin
    kCylinder,       // z in [0, h] (center: [−h/2, h/2]), radius r1 at the bottom, r2 at the top
    kTorus,          // around Z: major radius R (r1), minor radius r (r2), centred at the origin
    kLinearExtrude,  // shape × z in [0, h] (center: [−h/2, h/2])
    kRotateExtrude,  // shape in the XZ half plane x ≥ 0 (its x is the radius) swept about Z
    kPolyhedron,     // closed triangle mesh (a polyhedron, or an imported mesh leaf)
    kUnion,
    kDifference,     // children[0] minus the rest
    kIntersection,
  };
  Kind kind = Kind::kUnion;
  Affine3 transform;  // local → parent (multmatrix); the readers fold chains into this
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // kBox
  bool center = false;                             // kBox, kCylinder, kLinearExtrude
  double r = 0;                                    // kSphere
  double r1 = 0, r2 = 0, h = 0;                    // kCylinder (r1, r2, h), kTorus (R, r), kLinearExtrude (h)
  Shape2 shape;                                    // kLinearExtrude, kRotateExtrude
  Mesh mesh;                                       // kPolyhedron, in the node's frame
  std::vector<CsgNode> children;
  double fn = 0, fa = 12, fs = 2;                  // OpenSCAD tessellation of curved primitives
  SourceLoc loc;                                   // where the node is in its source, for errors
};

struct CsgTree {
  CsgNode root;
  std::string source;
  // Regularization tolerance, mm; 0: 1e-9 × (1 + the largest |coordinate| of the bounds).
  double eps = 0;
  // Offset of the solid, mm (for bounds, e.g. of a tessellation): positive operands are grown
  // by `offset` and subtracted ones shrunk by it (and the other way round for offset < 0), so
  // offset > 0 gives a superset of every solid whose primitives lie within `offset` of the
  // exact ones, offset < 0 a subset.
  double offset = 0;
  // Horizontal offset, mm: as `offset` but by a horizontal disk, so that horizontal faces stay in
  // place. Primitives standing upright (local Z along world Z) exactly; boxes under any frame by
  // the disk's extent along each local axis; an extrude, cylinder of equal radii, rotate_extrude,
  // torus or sphere that is scaled and then turned (so its local Z stands up or lies horizontal) by
  // the same solid in an orthonormal frame, standing (the upright offset) or lying (a segment
  // across the ray for an extrude, a radial and axial rectangle for a revolution); tilted ones and
  // cones by the 3-D offset, which contains it when growing and lies inside it when shrinking.
  // A shape under an uneven 2-D scale is offset through its frame, by more than the disk along
  // its short axis: a shrunk (subtracted) elliptic cutter leaves its floor high within that excess
  // of its walls. Polyhedra are not offset. Used with offset = 0 (as the conservative plane does):
  // with both set the turned primitives take the 3-D offset.
  double hoffset = 0;
};

// Axis-aligned world bounds (exact for boxes and polyhedra, tight for the other primitives;
// never smaller than the solid). Differences are bounded by their first child, intersections by
// the overlap of their children's bounds.
Bbox3 CsgBounds(const CsgTree& tree);

// Checks the tree: finite numbers, positive sizes, non-singular transforms, closed polyhedra,
// rotate_extrude shapes on x ≥ 0. The error names the node (its `loc`) and the value.
Status ValidateCsg(const CsgTree& tree);

struct CsgRenderStats {
  int64_t pixels = 0, pixelsHit = 0;
  int64_t primitives = 0;       // leaves of the tree
  int64_t primitiveTests = 0;   // ray–primitive interval computations (after bounds culling)
};

// The G-buffer of the tree on `grid`: depth (top z), normal, object (objectId where hit), face
// (the id of the bounding primitive: leaves numbered depth-first from 0). Threads: rows in
// parallel; the result does not depend on the schedule.
GBuffer RenderCsg(const CsgTree& tree, const Grid& grid, int32_t objectId = 0,
                  CsgRenderStats* stats = nullptr);

// The G-buffer of the tree seen through `rays` (view_rays.h) on the image-plane `grid`: depth =
// view z of the nearest surface (the top view is RenderCsg itself, bit for bit), normal in the
// view frame facing the viewer, object, face = the bounding primitive's id. Orthographic views
// render the tree mapped into the view frame (exact); perspective views intersect each pixel's
// ray with every primitive in its frame (exact for the analytic primitives; polyhedra by their
// triangles projected across the ray, with the rasterizer's watertight rule, at a cost of every
// triangle per pixel). A solid that reaches the near distance is shown cut there (normal +z).
// `rays` must pass ViewRays::Validate (render::RenderView checks it).
// Threads: rows in parallel; the result does not depend on the schedule.
GBuffer RenderCsgView(const CsgTree& tree, const ViewRays& rays, const Grid& grid, int32_t objectId = 0,
                      CsgRenderStats* stats = nullptr);

// The conservative max plane (depthHi): for every pixel cell, a height the solid never exceeds
// above it — the top of the solid grown horizontally by the cell's half diagonal (hoffset), at
// the cell's centre, plus kConservativeSlackMm; exact (to that slack and a few eps) on horizontal
// faces — of upright primitives, and of every primitive under a rotation that keeps a face
// horizontal (the axis permutations, turned about Z), curved tops with a horizontal tangent plane
// included — at most the growth's effect on slopes. False (and depthHi left empty) when the tree
// holds a polyhedron, which has no horizontal offset here.
bool RenderCsgConservativeMaxInto(const CsgTree& tree, GBuffer& buf);
bool CsgHasConservativePlane(const CsgTree& tree);  // no polyhedron in the tree

// The interval list of the tree along one world vertical line (x, y), bottom to top, for tests
// and for the cross-checks: pairs (z_lo, z_hi).
std::vector<std::pair<double, double>> CsgIntervalsAt(const CsgTree& tree, double x, double y);

// OpenSCAD's number of fragments for a circle of radius r.
int CircleFragments(double r, double fn, double fa, double fs);

// δ, mm: every tessellation of the tree whose circles are inscribed polygons with OpenSCAD's
// fragment counts (CsgToMesh's, OpenSCAD's STL export) lies between the solid offset by −δ and by
// +δ (CsgTree::offset). Per circle of radius r in n fragments r·(1/cos(π/n) − 1) (the inscribed
// polygon contains the circle of radius r·cos(π/n); the reciprocal form also covers a radial
// scaling), summed over a rotate_extrude's profile and its revolution, times the transforms'
// scale; spheres count twice (their rings are staggered).
double CsgTessellationBound(const CsgTree& tree);

}  // namespace gbuf
