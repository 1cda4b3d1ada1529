#include "render/geometry.h"

#include <Eigen/Geometry>

#include <unordered_map>

namespace render {

SceneGeometry BuildGeometry(const Scene& scene) {
  SceneGeometry g;
  for (size_t oi = 0; oi < scene.objects.size(); ++oi) {
    const gbuf::Mesh welded = gbuf::WeldExact(scene.objects[oi].mesh);
    const gbuf::MeshStats st = gbuf::AnalyzeMesh(welded);
    const bool closed = st.closed() && st.inconsistentEdges == 0;
    const int32_t v0 = static_cast<int32_t>(g.vertices.size());
    const int32_t t0 = g.size();
    g.vertices.insert(g.vertices.end(), welded.vertices.begin(), welded.vertices.end());
    // Directed edge (u, v) -> triangle running it; a second one marks it non-manifold (-2).
    std::unordered_map<uint64_t, int32_t> edges;
    edges.reserve(welded.triangles.size() * 3);
    auto key = [](int32_t a, int32_t b) {
      return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
    };
    for (size_t t = 0; t < welded.triangles.size(); ++t) {
      const auto& tri = welded.triangles[t];
      for (int k = 0; k < 3; ++k) {
        auto [it, fresh] = edges.emplace(key(tri[k], tri[(k + 1) % 3]), static_cast<int32_t>(t));
        if (!fresh) it->second = -2;
      }
    }
    for (size_t t = 0; t < welded.triangles.size(); ++t) {
      const auto& tri = welded.triangles[t];
      std::array<int32_t, 3> nb{-1, -1, -1};
      for (int k = 0; k < 3; ++k) {
        const int32_t a = tri[k], b = tri[(k + 1) % 3];
        const auto own = edges.find(key(a, b));
        const auto rev = edges.find(key(b, a));
        if (own != edges.end() && own->second >= 0 && rev != edges.end() && rev->second >= 0)
          nb[k] = t0 + rev->second;
      }
      g.triangles.push_back({v0 + tri[0], v0 + tri[1], v0 + tri[2]});
      g.neighbors.push_back(nb);
      g.object.push_back(static_cast<int32_t>(oi));
      g.closed.push_back(closed ? 1 : 0);
      std::array<Vec2, 3> uv{};
      const Object& obj = scene.objects[oi];
      if (obj.uv.size() == obj.mesh.vertices.size())  // welding keeps the triangles and their order
        for (int k = 0; k < 3; ++k) {
          const auto& w = obj.uv[static_cast<size_t>(obj.mesh.triangles[t][k])];
          uv[static_cast<size_t>(k)] = {w.x(), w.y()};
        }
      g.uv.push_back(uv);
      const Vec3& a = welded.vertices[tri[0]];
      const Vec3 n = (welded.vertices[tri[1]] - a).cross(welded.vertices[tri[2]] - a);
      const double len = n.norm();
      if (len > 0 && std::isfinite(len)) {
        g.normals.push_back(n / len);
      } else {
        g.normals.push_back(Vec3::Zero());
        ++g.degenerate;
      }
    }
  }
  return g;
}

}  // namespace render
