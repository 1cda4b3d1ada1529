#include "gbuf/mesh.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_map>

namespace gbuf {

Bbox3 Mesh::Bounds() const {
  Bbox3 b;
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) b.Add(vertices[t[k]]);
  return b;
}

namespace {

struct KeyHash {
  size_t operator()(const std::array<uint64_t, 3>& k) const {
    uint64_t h = k[0] * 0x9E3779B97F4A7C15ull;
    h ^= k[1] + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= k[2] + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<size_t>(h);
  }
};

// Bit pattern with −0 folded into +0, so "−0" and "0" weld (tetrahedronMinusZero.bin.stl).
uint64_t Bits(double v) { return std::bit_cast<uint64_t>(v + 0.0); }

// Welded index per original vertex.
std::vector<int32_t> WeldMap(const Mesh& m, int32_t* outCount) {
  std::unordered_map<std::array<uint64_t, 3>, int32_t, KeyHash> ids;
  ids.reserve(m.vertices.size());
  std::vector<int32_t> map(m.vertices.size());
  int32_t next = 0;
  for (size_t i = 0; i < m.vertices.size(); ++i) {
    const auto& p = m.vertices[i];
    auto [it, inserted] = ids.try_emplace({Bits(p.x()), Bits(p.y()), Bits(p.z())}, next);
    if (inserted) ++next;
    map[i] = it->second;
  }
  *outCount = next;
  return map;
}

}  // namespace

bool IsDegenerate(const Mesh& m, int t) {
  const Eigen::Vector3d &a = m.v(t, 0), &b = m.v(t, 1), &c = m.v(t, 2);
  const double l2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  if (l2 == 0) return true;
  // |(b−a)×(c−a)| is twice the area; relative to L² it is the sine of the smallest angle scale.
  // Below 64 ulps of 1 the triangle's shape is decided by rounding, not by the model.
  const double cross = (b - a).cross(c - a).norm();
  return cross <= 64 * std::numeric_limits<double>::epsilon() * l2;
}

MeshStats AnalyzeMesh(const Mesh& m) {
  MeshStats s;
  s.triangles = static_cast<int64_t>(m.triangles.size());
  s.bounds = m.Bounds();
  int32_t nv = 0;
  const std::vector<int32_t> weld = WeldMap(m, &nv);
  s.vertices = nv;

  // Each edge as (lo, hi, forward?) — sorted, runs of equal (lo, hi) are one edge.
  struct E {
    int32_t lo, hi;
    bool fwd;
  };
  std::vector<E> edges;
  edges.reserve(m.triangles.size() * 3);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    if (IsDegenerate(m, static_cast<int>(t))) ++s.degenerateTriangles;
    for (int k = 0; k < 3; ++k) {
      const int32_t a = weld[m.triangles[t][k]], b = weld[m.triangles[t][(k + 1) % 3]];
      if (a == b) continue;  // collapsed edge of a degenerate triangle
      edges.push_back({std::min(a, b), std::max(a, b), a < b});
    }
  }
  std::sort(edges.begin(), edges.end(),
            [](const E& x, const E& y) { return x.lo != y.lo ? x.lo < y.lo : x.hi < y.hi; });
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    int fwd = 0;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) {
      fwd += edges[j].fwd ? 1 : 0;
      ++j;
    }
    const size_t n = j - i;
    if (n == 1) ++s.boundaryEdges;
    if (n >= 3) ++s.nonManifoldEdges;
    if (n == 2 && fwd != 1) ++s.inconsistentEdges;
    i = j;
  }
  return s;
}

Mesh CapHoles(const Mesh& m, CapReport* report) {
  CapReport rep;
  Mesh out = WeldExact(m);
  // Boundary edges: used by one triangle only.
  auto key = [](int32_t a, int32_t b) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(std::min(a, b))) << 32) |
           static_cast<uint32_t>(std::max(a, b));
  };
  std::unordered_map<uint64_t, int> count;
  count.reserve(out.triangles.size() * 2);
  for (const auto& t : out.triangles)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = t[k], b = t[(k + 1) % 3];
      if (a != b) ++count[key(a, b)];
    }
  // The boundary runs against the triangle's winding on the missing side: the cap's edge is b→a.
  std::multimap<int32_t, int32_t> next;  // from → to, for the cap's traversal
  for (const auto& t : out.triangles)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = t[k], b = t[(k + 1) % 3];
      if (a != b && count[key(a, b)] == 1) next.emplace(b, a);
    }
  while (!next.empty()) {
    // Trace one loop from any open half-edge; stop when it closes or runs into a dead end.
    std::vector<int32_t> loop{next.begin()->first};
    int32_t cur = next.begin()->second;
    next.erase(next.begin());
    bool closed = false;
    while (loop.size() <= out.vertices.size()) {
      if (cur == loop.front()) {
        closed = true;
        break;
      }
      loop.push_back(cur);
      auto it = next.find(cur);
      if (it == next.end()) break;
      cur = it->second;
      next.erase(it);
    }
    if (!closed || loop.size() < 3) {
      ++rep.leftOpen;
      continue;
    }
    // A fan from the boundary's centroid.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int32_t v : loop) c += out.vertices[static_cast<size_t>(v)];
    c /= static_cast<double>(loop.size());
    const int32_t ci = static_cast<int32_t>(out.vertices.size());
    out.vertices.push_back(c);
    for (size_t k = 0; k < loop.size(); ++k)
      out.triangles.push_back({loop[k], loop[(k + 1) % loop.size()], ci});
    ++rep.capped;
  }
  if (report) *report = rep;
  return out;
}

Mesh WeldExact(const Mesh& m) {
  int32_t nv = 0;
  const std::vector<int32_t> weld = WeldMap(m, &nv);
  Mesh out;
  out.vertices.resize(static_cast<size_t>(nv));
  for (size_t i = 0; i < m.vertices.size(); ++i) out.vertices[weld[i]] = m.vertices[i];
  out.triangles.reserve(m.triangles.size());
  for (const auto& t : m.triangles) out.triangles.push_back({weld[t[0]], weld[t[1]], weld[t[2]]});
  return out;
}

Mesh Translated(const Mesh& m, const Eigen::Vector3d& d) {
  Mesh out;
  out.triangles = m.triangles;
  out.vertices.reserve(m.vertices.size());
  for (const auto& p : m.vertices) out.vertices.push_back(p + d);
  return out;
}

Mesh Place(const Mesh& m, const Placement& pl) {
  Mesh out;
  out.triangles = m.triangles;
  out.vertices.reserve(m.vertices.size());
  for (const auto& p : m.vertices) {
    // Y-up to Z-up is a +90° rotation about X: (x, y, z) -> (x, −z, y). Keeps handedness.
    out.vertices.push_back(pl.up == UpAxis::kY ? Eigen::Vector3d(p.x(), -p.z(), p.y()) : p);
  }
  double scale = pl.scale;
  if (pl.fitMm > 0) {
    const double ext = out.Bounds().size().maxCoeff();
    if (ext > 0) scale = pl.fitMm / ext;
  }
  if (scale != 1.0)
    for (auto& p : out.vertices) p *= scale;
  if (pl.toOrigin) {
    const Eigen::Vector3d lo = out.Bounds().min;
    for (auto& p : out.vertices) p -= lo;
  }
  return out;
}

}  // namespace gbuf
