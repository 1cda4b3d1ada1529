// Meshes with known geometry for the tests: planes, boxes, tessellated spheres, height fields.
#pragma once

#include <cmath>
#include <functional>
#include <numbers>

#include "gbuf/mesh.h"

namespace testmesh {

// Adds a triangle by coordinates (no vertex sharing: fine for drop-cutter and rendering).
inline void AddTri(gbuf::Mesh& m, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                   const Eigen::Vector3d& c) {
  const int32_t n = static_cast<int32_t>(m.vertices.size());
  m.vertices.push_back(a);
  m.vertices.push_back(b);
  m.vertices.push_back(c);
  m.triangles.push_back({n, n + 1, n + 2});
}

// The plane z = z0 + mx·x + my·y over [x0, x1] × [y0, y1], as two triangles (normals up).
inline gbuf::Mesh Plane(double x0, double y0, double x1, double y1, double z0, double mx, double my) {
  gbuf::Mesh m;
  auto z = [&](double x, double y) { return z0 + mx * x + my * y; };
  const Eigen::Vector3d a(x0, y0, z(x0, y0)), b(x1, y0, z(x1, y0)), c(x1, y1, z(x1, y1)),
      d(x0, y1, z(x0, y1));
  AddTri(m, a, b, c);
  AddTri(m, a, c, d);
  return m;
}

// Closed axis-aligned box, outward normals, shared vertices.
inline gbuf::Mesh Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  gbuf::Mesh m;
  for (int k = 0; k < 8; ++k)
    m.vertices.emplace_back(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
  // Faces as quads (counter-clockwise seen from outside), split into two triangles.
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.triangles.push_back({f[0], f[1], f[2]});
    m.triangles.push_back({f[0], f[2], f[3]});
  }
  return m;
}

// UV sphere with vertices exactly on the sphere (the mesh lies inside it).
inline gbuf::Mesh Sphere(const Eigen::Vector3d& c, double r, int rings, int segments) {
  gbuf::Mesh m;
  for (int i = 0; i <= rings; ++i) {
    const double th = std::numbers::pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * std::numbers::pi * j / segments;
      m.vertices.emplace_back(c.x() + r * std::sin(th) * std::cos(ph), c.y() + r * std::sin(th) * std::sin(ph),
                              c.z() + r * std::cos(th));
    }
  }
  auto id = [&](int i, int j) { return i * segments + (j % segments); };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      // Outward: from the +z pole downward, (i,j) (i+1,j) (i+1,j+1) is counter-clockwise outside.
      if (i > 0) m.triangles.push_back({id(i, j), id(i + 1, j), id(i, j + 1)});
      if (i + 1 < rings) m.triangles.push_back({id(i, j + 1), id(i + 1, j), id(i + 1, j + 1)});
    }
  return m;
}

// Height field z = f(x, y) over [x0, x1] × [y0, y1] on an n × n grid of cells (top only).
inline gbuf::Mesh HeightField(double x0, double y0, double x1, double y1, int n,
                              const std::function<double(double, double)>& f) {
  gbuf::Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double x = x0 + (x1 - x0) * i / n, y = y0 + (y1 - y0) * j / n;
      m.vertices.emplace_back(x, y, f(x, y));
    }
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

inline gbuf::Mesh Concat(gbuf::Mesh a, const gbuf::Mesh& b) {
  const int32_t off = static_cast<int32_t>(a.vertices.size());
  a.vertices.insert(a.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (auto t : b.triangles) a.triangles.push_back({t[0] + off, t[1] + off, t[2] + off});
  return a;
}

}  // namespace testmesh
