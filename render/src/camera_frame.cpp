#include "camera_frame.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

namespace render {

std::vector<int8_t> SolidOrientation(const SceneGeometry& g, size_t objects, std::vector<gbuf::Bbox3>& boxes) {
  const size_t no = objects;
  std::vector<double> vol(no, 0.0);
  std::vector<uint8_t> closed(no, 1);
  boxes.assign(no, gbuf::Bbox3{});
  for (int32_t t = 0; t < g.size(); ++t) {
    const size_t o = static_cast<size_t>(g.object[static_cast<size_t>(t)]);
    for (int k = 0; k < 3; ++k) boxes[o].Add(g.v(t, k));
    if (!g.closed[static_cast<size_t>(t)]) closed[o] = 0;
  }
  for (int32_t t = 0; t < g.size(); ++t) {
    const size_t o = static_cast<size_t>(g.object[static_cast<size_t>(t)]);
    const Vec3 c = 0.5 * (boxes[o].min + boxes[o].max);  // re-centred: the volume's rounding stays small
    vol[o] += (g.v(t, 0) - c).dot((g.v(t, 1) - c).cross(g.v(t, 2) - c));
  }
  std::vector<int8_t> out(no, 0);
  for (size_t o = 0; o < no; ++o)
    if (closed[o] && vol[o] != 0) out[o] = vol[o] > 0 ? 1 : -1;
  return out;
}

ProjectedScene ProjectScene(const SceneGeometry& g, size_t objects, const CameraFrame& cam,
                            const std::vector<uint8_t>& include) {
  ProjectedScene ps;
  ps.xs.width = cam.width;
  ps.xs.height = cam.height;
  std::vector<gbuf::Bbox3> boxes;
  const std::vector<int8_t> orient = SolidOrientation(g, objects, boxes);
  // A view outside a solid's box (by more than the near distance) sees none of its back faces.
  std::vector<uint8_t> outside(orient.size(), 0);
  for (size_t o = 0; o < orient.size(); ++o) {
    if (orient[o] == 0 || boxes[o].empty) continue;
    double minFwd = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 8; ++k) {
      const Vec3 c((k & 1) ? boxes[o].max.x() : boxes[o].min.x(), (k & 2) ? boxes[o].max.y() : boxes[o].min.y(),
                   (k & 4) ? boxes[o].max.z() : boxes[o].min.z());
      minFwd = std::min(minFwd, cam.Forward(c));
    }
    if (cam.ortho) {
      outside[o] = minFwd > 0;
    } else {
      const Vec3 nearest = cam.eye.cwiseMax(boxes[o].min).cwiseMin(boxes[o].max);
      outside[o] = (nearest - cam.eye).norm() > 2 * cam.nearDist;
    }
  }
  std::vector<int32_t> vmap(g.vertices.size(), -1);
  std::unordered_map<uint64_t, int32_t> cut;  // near-plane points by edge (lower index first)
  auto vertex = [&](int32_t gv) {
    int32_t& m = vmap[static_cast<size_t>(gv)];
    if (m < 0) {
      m = static_cast<int32_t>(ps.xs.vertices.size());
      ps.xs.vertices.push_back(cam.ToPixel(g.vertices[static_cast<size_t>(gv)]));
    }
    return m;
  };
  auto cutVertex = [&](int32_t a, int32_t b) {
    if (a > b) std::swap(a, b);
    const uint64_t key = (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
    auto it = cut.find(key);
    if (it != cut.end()) return it->second;
    const Vec3& va = g.vertices[static_cast<size_t>(a)];
    const Vec3& vb = g.vertices[static_cast<size_t>(b)];
    const double za = cam.Forward(va) - cam.nearDist, zb = cam.Forward(vb) - cam.nearDist;
    const Vec3 p = va + (za / (za - zb)) * (vb - va);
    const int32_t id = static_cast<int32_t>(ps.xs.vertices.size());
    ps.xs.vertices.push_back(cam.ToPixel(p));
    cut.emplace(key, id);
    return id;
  };
  // Frustum side planes with a relative margin (a saving only: what passes is clipped exactly).
  const double mw = cam.halfW * (1 + 1e-6), mh = cam.halfH * (1 + 1e-6);
  for (int32_t t = 0; t < g.size(); ++t) {
    if (!include.empty() && !include[static_cast<size_t>(t)]) continue;
    const Vec3& n = g.normals[static_cast<size_t>(t)];
    if (n.isZero()) continue;
    const size_t o = static_cast<size_t>(g.object[static_cast<size_t>(t)]);
    const Vec3& p0 = g.v(t, 0);
    const double k = n.dot(cam.eye - p0);
    if (outside[o]) {
      const double facing = cam.ortho ? -n.dot(cam.fwd) : k;
      if (orient[o] * facing <= 0) {
        ++ps.culled;
        continue;
      }
    }
    bool out = false;
    {
      double lx[3], ly[3], lz[3];
      for (int j = 0; j < 3; ++j) {
        const Vec3 v = g.v(t, j) - cam.eye;
        lx[j] = cam.right.dot(v);
        ly[j] = cam.up.dot(v);
        lz[j] = cam.fwd.dot(v);
      }
      auto all = [&](auto pred) { return pred(0) && pred(1) && pred(2); };
      if (cam.ortho) {
        out = all([&](int j) { return lx[j] > mw; }) || all([&](int j) { return lx[j] < -mw; }) ||
              all([&](int j) { return ly[j] > mh; }) || all([&](int j) { return ly[j] < -mh; });
      } else {
        out = all([&](int j) { return lx[j] > mw * lz[j]; }) || all([&](int j) { return lx[j] < -mw * lz[j]; }) ||
              all([&](int j) { return ly[j] > mh * lz[j]; }) || all([&](int j) { return ly[j] < -mh * lz[j]; });
      }
      out = out || all([&](int j) { return lz[j] <= cam.nearDist; });
    }
    if (out) continue;
    // Depth in pixel coordinates (larger nearer): perspective 1/z, ortho −z, from the plane.
    std::array<double, 3> d;
    const double nr = n.dot(cam.right), nu = n.dot(cam.up), nf = n.dot(cam.fwd);
    if (cam.ortho) {
      if (nf == 0) continue;
      d = {cam.pitch * nr / nf, -cam.pitch * nu / nf, (k - cam.halfW * nr + cam.halfH * nu) / nf};
    } else {
      if (k == 0) continue;
      d = {-cam.pitch * nr / k, cam.pitch * nu / k, -(nf - cam.halfW * nr + cam.halfH * nu) / k};
    }
    const auto& tri = g.triangles[static_cast<size_t>(t)];
    double z[3];
    int front = 0;
    for (int j = 0; j < 3; ++j) {
      z[j] = cam.Forward(g.vertices[static_cast<size_t>(tri[j])]) - cam.nearDist;
      front += z[j] > 0;
    }
    auto add = [&](int32_t a, int32_t b, int32_t c) {
      ps.xs.triangles.push_back({a, b, c});
      ps.xs.depth.push_back(d);
      ps.source.push_back(t);
    };
    if (front == 3) {
      add(vertex(tri[0]), vertex(tri[1]), vertex(tri[2]));
      continue;
    }
    int32_t poly[4];
    int np = 0;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3;
      if (z[j] > 0) poly[np++] = vertex(tri[j]);
      if ((z[j] > 0) != (z[j1] > 0)) poly[np++] = cutVertex(tri[j], tri[j1]);
    }
    for (int j = 1; j + 1 < np; ++j) add(poly[0], poly[j], poly[j + 1]);
  }
  return ps;
}

}  // namespace render
