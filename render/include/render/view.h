// Views: G-buffers of parts from any camera (issue 20). Orthographic or perspective, from the top,
// front, side, an isometric corner or a given eye and target, for meshes, CSG trees and volumes.
// The tool-axis G-buffer (gbuf::RenderMesh / RenderCsg / RenderVolume along −Z) is the top
// orthographic case: there the view buffer's depth is world z on the same grid.
//
// Frames and planes: see gbuf/view_rays.h. A view buffer holds, on the image-plane grid,
//   depth   view z of the nearest surface, mm (larger is nearer)         empty: gbuf::kNoHit
//   normal  unit normal in the view frame, turned toward the viewer      empty: (0, 0, 0)
//   object  ViewObject::id of what is seen                               empty: gbuf::kNoObject
//   face    triangle (meshes), primitive (CSG) or lattice cell (volumes) empty: gbuf::kNoObject
//   patch   smooth patch of a mesh (triangles joined across edges whose dihedral angle is below
//           ViewOptions::smoothAngleDeg), the primitive of a CSG tree, or the one surface of a
//           volume; unique over the objects of the view                 empty: gbuf::kNoObject
//   back    1 where the surface seen is a mesh's back (its inside, through a hole of an open mesh
//           or an inverted winding)
//
// Units: mm in the world; image-plane coordinates in mm (orthographic) or tangents (perspective).
// Threads: rendering uses oneTBB internally; results do not depend on the schedule. Values only:
// nothing here reads or writes files.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gbuf/base/status.h"
#include "gbuf/csg.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"
#include "gbuf/view_rays.h"
#include "gbuf/volume.h"

namespace render {

enum class ViewKind { kTop, kFront, kSide, kIso, kCamera };

// What the user asks for: a named view or an eye and a target.
struct CameraSpec {
  ViewKind kind = ViewKind::kIso;
  Eigen::Vector3d eye = Eigen::Vector3d::Zero();     // kCamera, world mm
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  // kCamera, world mm
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();     // the world direction that points up on screen
  double fovDeg = 0;  // 0: orthographic; else perspective with this vertical full angle (0, 170)
};

// "top", "front", "side", "iso", or "camera:EX,EY,EZ,TX,TY,TZ[,FOV]" (eye and target in mm; FOV
// in degrees, 0 or absent: orthographic along eye → target). `fovDeg` applies to the named views
// (0: orthographic). Errors name the text and the bad field.
gbuf::Expected<CameraSpec> ParseView(const std::string& text, double fovDeg = 0);
const char* ViewKindName(ViewKind k);  // "top", "front", "side", "iso", "camera"

// A framed view: the rays and the image-plane grid of the picture (grid.nx × grid.ny pixels).
struct View {
  gbuf::ViewRays rays;
  gbuf::Grid grid;
  CameraSpec spec;
  Eigen::Vector3d eye = Eigen::Vector3d::Zero();  // perspective: the eye; orthographic: unused

  // Size on the surface of one pixel at view z (a plane facing the viewer), mm.
  double FootprintMm(double viewZ) const { return rays.perspective ? grid.h * -viewZ : grid.h; }
};

// Frames the view around `bounds` (world mm): the picture `widthPx` wide and `heightPx` high
// (heightPx 0: as high as the part's aspect needs), the projected box plus `marginFrac` of its size
// on each side. Named perspective views put the eye on the view axis far enough for the bounding
// sphere to fit the field; a kCamera view honours its eye, target and field of view (orthographic:
// the picture fits the projected box). Errors: empty bounds, bad sizes, eye on the target, up along
// the view axis, or (perspective) a box that lies behind the eye.
gbuf::Expected<View> FrameView(const CameraSpec& spec, const gbuf::Bbox3& bounds, int widthPx, int heightPx = 0,
                               double marginFrac = 0.04);

// The top orthographic view on a given grid (a tool-axis grid in world mm).
View TopView(const gbuf::Grid& grid);

struct ViewObject {
  const gbuf::Mesh* mesh = nullptr;     // exactly one of these three
  const gbuf::CsgTree* csg = nullptr;
  const gbuf::Volume* volume = nullptr;
  int32_t id = 0;                       // written to the object plane
};

struct ViewOptions {
  // Two triangles of a mesh sharing an edge lie in one smooth patch when the angle between their
  // normals is below this (the crease angle of the line drawing: NprParams::creaseAngleDeg).
  double smoothAngleDeg = 30;
};

struct ViewStats {
  int64_t pixels = 0, pixelsHit = 0;
  int64_t triangles = 0;       // mesh triangles drawn (after clipping at the near plane)
  int64_t patches = 0;         // patch ids handed out
  int64_t backPixels = 0;      // pixels seeing a mesh's back
};

struct ViewBuffer {
  View view;
  gbuf::GBuffer gb;                   // on view.grid (see the planes above)
  gbuf::Raster<int32_t> patch;
  gbuf::Raster<uint8_t> back;
  // Per patch id: 1 when the patch is a smooth patch of a mesh (its creases are exactly its
  // boundaries), 0 for CSG primitives and volumes (creases come from the normals alone).
  std::vector<uint8_t> smoothPatch;
  // Shading normals (view frame, toward the viewer): on meshes the vertex normals of each smooth
  // patch (area-weighted face normals around the vertex) interpolated across the triangle, so
  // tone, toon bands and hatching do not show the facets; elsewhere the normal plane itself.
  // Empty when it would equal `normal`. Lines always use the geometric normals.
  gbuf::Raster<gbuf::Normal3f> shade;
  const gbuf::Raster<gbuf::Normal3f>& ShadingNormals() const { return shade.empty() ? gb.normal : shade; }

  const gbuf::Grid& grid() const { return view.grid; }
  bool hit(int i, int j) const { return gb.depth.at(i, j) != gbuf::kNoHit; }
  Eigen::Vector3d ViewPoint(int i, int j) const {
    return view.rays.ViewPoint(view.grid.cx(i), view.grid.cy(j), gb.depth.at(i, j));
  }
  Eigen::Vector3d WorldPoint(int i, int j) const { return view.rays.ToWorld(ViewPoint(i, j)); }
  double FootprintMm(int i, int j) const { return view.FootprintMm(gb.depth.at(i, j)); }
};

// Renders the objects through the view and keeps, per pixel, the nearest. Meshes are transformed
// into the view frame (perspective: clipped at the near plane and projected, the depth
// interpolated as 1/distance, which is linear on the screen) and drawn by gbuf's watertight
// rasterizer; CSG trees and volumes are ray-cast (gbuf::RenderCsgView, RenderVolumeView).
// Errors: an invalid view or grid, an object with not exactly one part, a non-finite vertex.
gbuf::Expected<ViewBuffer> RenderView(const std::vector<ViewObject>& objects, const View& view,
                                      const ViewOptions& opt = {}, ViewStats* stats = nullptr);

// The view buffer of a height field (a stock, a CL map, a tool-axis depth plane) seen from the
// top: depth = z on z's own grid, normals from central differences (one-sided at the edge of
// what is hit), one patch. Cells equal to `empty` (or not finite) are not hit.
ViewBuffer HeightFieldView(const gbuf::Raster<double>& z, double empty = gbuf::kNoHit, int32_t objectId = 0);

// Smooth patches of a mesh: per triangle, the id of its patch (0..count−1, in triangle order of
// first appearance). Triangles are joined across an edge (vertices welded where bit-identical)
// that exactly two triangles share, traversed in opposite directions, when their normals differ
// by less than `angleDeg`. Degenerate triangles join nothing and form patches of their own.
std::vector<int32_t> SmoothPatches(const gbuf::Mesh& mesh, double angleDeg, int32_t* count = nullptr);

// A closed-enough mesh of a height field for views from the side (two triangles per cell over
// the cells whose four centres are hit, plus walls down to `floorZ` along the edges of what is
// hit), resampled to at most maxCells cells along the longer axis.
gbuf::Mesh HeightFieldMesh(const gbuf::Raster<double>& z, double empty, double floorZ, int maxCells = 600);

}  // namespace render
