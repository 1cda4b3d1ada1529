// Private to render/: a camera's frame (eye, axes, screen extents) and its pixel grid, and the
// projection of a scene's triangles into a cross scan input (pixel coordinates, affine depth).
#pragma once

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <vector>

#include "render/cross_scan.h"
#include "render/geometry.h"
#include "render/scene.h"

namespace render {

struct CameraFrame {
  Vec3 eye, fwd, right, up;
  bool ortho = false;
  double halfW = 0, halfH = 0;  // screen extents: scene units (ortho) or tan (perspective)
  int width = 0, height = 0;    // pixels
  double pitch = 0;             // screen units per pixel
  double nearDist = 0;          // perspective: what is nearer than this is clipped away

  void Ray(double sx, double sy, Vec3& o, Vec3& d) const {
    if (ortho) {
      o = eye + sx * right + sy * up;
      d = fwd;
    } else {
      o = eye;
      d = (fwd + sx * right + sy * up).normalized();
    }
  }
  double Forward(const Vec3& x) const { return fwd.dot(x - eye); }
  Vec3 ToScreen(const Vec3& x) const {
    const Vec3 v = x - eye;
    const double zf = fwd.dot(v);
    if (ortho) return {right.dot(v), up.dot(v), -zf};
    return {right.dot(v) / zf, up.dot(v) / zf, 1.0 / zf};  // 1/z is affine over a screen triangle
  }
  // Pixel coordinates: x right from the left edge, y down from the top edge, in pixels.
  Vec2 ToPixel(const Vec3& x) const {
    const Vec3 s = ToScreen(x);
    return {(s.x() + halfW) / pitch, (halfH - s.y()) / pitch};
  }
  double ScreenX(double px) const { return px * pitch - halfW; }
  double ScreenY(double py) const { return halfH - py * pitch; }
  // The ray through pixel point (px, py).
  void PixelRay(double px, double py, Vec3& o, Vec3& d) const { Ray(ScreenX(px), ScreenY(py), o, d); }
  // Where the ray through pixel point (px, py) meets the plane n·(x − p0) = 0 (no check).
  Vec3 PixelOnPlane(double px, double py, const Vec3& n, const Vec3& p0) const {
    Vec3 o, d;
    Ray(ScreenX(px), ScreenY(py), o, d);
    return o + (n.dot(p0 - o) / n.dot(d)) * d;
  }
  // In front of the near plane (perspective) or the eye plane (ortho).
  bool InFront(const Vec3& x) const { return Forward(x) > nearDist; }
};

// The scene camera. nearDist: the eye plane for ortho; 1e-6 of the scene's extent in front of a
// pinhole (what BuildScreenMesh of the supersampled path clips at).
inline CameraFrame MakeCamera(const Camera& c, const gbuf::Bbox3& sceneBox) {
  CameraFrame f;
  f.eye = c.eye;
  f.fwd = (c.target - c.eye).normalized();
  f.right = f.fwd.cross(c.up).normalized();
  f.up = f.right.cross(f.fwd);
  f.ortho = c.type == CameraType::kOrtho;
  f.halfW = f.ortho ? 0.5 * c.widthUnits : std::tan(0.5 * c.fovDeg * std::numbers::pi / 180.0);
  f.halfH = f.halfW * c.height / c.width;
  f.width = c.width;
  f.height = c.height;
  f.pitch = 2 * f.halfW / c.width;
  f.nearDist = f.ortho ? 0.0 : 1e-6 * std::max(sceneBox.diagonal(), (sceneBox.max - c.eye).norm());
  return f;
}

// Face `face` (0..5: +X, −X, +Y, −Y, +Z, −Z) of a cube about `centre`: a 90° perspective view
// of resolution × resolution pixels whose screen extents are exactly ±1, so the six windows
// meet along the cube's edges with nothing between them.
inline CameraFrame MakeCubeFace(const Vec3& centre, int face, int resolution, double nearDist) {
  static const double kAxis[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  static const double kUp[6][3] = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 1, 0}, {0, 1, 0}};
  CameraFrame f;
  f.eye = centre;
  f.fwd = Vec3(kAxis[face][0], kAxis[face][1], kAxis[face][2]);
  const Vec3 up(kUp[face][0], kUp[face][1], kUp[face][2]);
  f.right = f.fwd.cross(up);
  f.up = f.right.cross(f.fwd);
  f.ortho = false;
  f.halfW = f.halfH = 1;
  f.width = f.height = resolution;
  f.pitch = 2.0 / resolution;
  f.nearDist = nearDist;
  return f;
}

// Per object: +1 a closed, consistently wound mesh wound outward (positive signed volume), −1
// wound inward, 0 open (or non-manifold). A view from outside such a solid's bounding box sees
// none of the faces that turn away from it: each ray through them meets a facing one first.
std::vector<int8_t> SolidOrientation(const SceneGeometry& g, size_t objects, std::vector<gbuf::Bbox3>& boxes);

struct ProjectedScene {
  XsScene xs;
  std::vector<int32_t> source;  // per XsScene triangle: the SceneGeometry triangle
  int64_t culled = 0;           // faces turned away from the view, on closed solids seen from outside
};

// The triangles with include[t] != 0 (empty: all) as the camera sees them: clipped to its near
// plane (new vertices computed from the edge's lower-numbered end, so neighbours share them),
// back faces of closed solids dropped where the view is outside the solid's box, triangles
// entirely outside the frustum's side planes dropped (with a margin: this is only a saving).
ProjectedScene ProjectScene(const SceneGeometry& g, size_t objects, const CameraFrame& cam,
                            const std::vector<uint8_t>& include);

}  // namespace render
