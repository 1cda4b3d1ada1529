// The scene's triangles as one flat occluder set: what the light clipper and the ray-oriented
// buffers read per triangle. Built once per render; read-only afterwards (shared by threads).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "render/scene.h"

namespace render {

// A point or vector in a 2-D frame (a light's plane, an image's pixel coordinates).
struct Vec2 {
  double x = 0, y = 0;
};

struct SceneGeometry {
  // Every object's vertices, welded per object (bit-identical coordinates merged, so shared
  // vertices project to bit-identical points and shared edges cancel exactly in the clipper).
  std::vector<Vec3> vertices;
  std::vector<std::array<int32_t, 3>> triangles;  // indices into vertices
  // neighbors[t][k]: the triangle that runs edge k of t (v_k → v_k+1) the other way, or −1 when
  // the edge is a boundary, non-manifold, or its neighbour is wound the other way.
  std::vector<std::array<int32_t, 3>> neighbors;
  std::vector<int32_t> object;   // index into Scene::objects
  std::vector<uint8_t> closed;   // 1: the triangle's object is a closed, consistently wound mesh
  std::vector<Vec3> normals;     // unit geometric normals (right-hand rule); zero if degenerate
  // Texture coordinates at each triangle's corners (from Object::uv; zeros where it has none).
  std::vector<std::array<Vec2, 3>> uv;
  int64_t degenerate = 0;        // triangles of zero area (never occlude, never seen)

  int32_t size() const { return static_cast<int32_t>(triangles.size()); }
  const Vec3& v(int32_t t, int k) const { return vertices[static_cast<size_t>(triangles[t][k])]; }
};

SceneGeometry BuildGeometry(const Scene& scene);

}  // namespace render
