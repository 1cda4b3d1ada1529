// Object-space ground truth for line drawings, written for the tests and the benchmark, sharing no
// code with render/: the silhouette, crease and border edges of a mesh (its faces welded here),
// projected by this file's own camera arithmetic and visibility-tested by casting a ray from each
// sample toward the viewer against every triangle the sample's screen tile may hold
// (Möller–Trumbore, in double).
//
// A view is given as numbers only (the frame, the eye, the image-plane grid), so what is checked
// against the renderer is its picture, not its code.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gbuf/mesh.h"

namespace oracle {

using Eigen::Vector3d;

struct Camera {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // columns: right, up, toward the viewer
  Vector3d origin = Vector3d::Zero();               // perspective: the eye
  bool perspective = false;
  double nearMm = 0;
  double x0 = 0, y0 = 0, h = 1;  // image plane: pixel (i, j) covers [x0 + i h, x0 + (i+1) h] × ...
  int nx = 0, ny = 0;

  // Continuous pixel coordinates (pixel (i, j)'s centre at (i + ½, j + ½)) and the distance in
  // front of the viewer (perspective: along the axis; orthographic: along −back from the origin).
  bool Project(const Vector3d& w, double& px, double& py, double& dist) const {
    const Vector3d v = R.transpose() * (w - origin);
    dist = -v.z();
    double u = v.x(), t = v.y();
    if (perspective) {
      if (!(dist > nearMm)) return false;
      u /= dist;
      t /= dist;
    }
    px = (u - x0) / h;
    py = (t - y0) / h;
    return true;
  }
  // The unit direction from a point toward the viewer.
  Vector3d TowardViewer(const Vector3d& w) const {
    return perspective ? Vector3d((origin - w).normalized()) : Vector3d(R.col(2));
  }
};

enum class EdgeKind { kSilhouette, kCrease, kBorder };

struct Edge {
  int32_t a, b;     // welded vertex ids
  int32_t f0, f1;   // faces (f1 = −1: border)
  EdgeKind kind;
};

struct Sample {
  double px, py;
  EdgeKind kind;
};

class GroundTruth {
 public:
  GroundTruth(const gbuf::Mesh& mesh, const Camera& cam, double creaseAngleDeg) : cam_(cam) {
    // Weld bit-identical vertices.
    std::map<std::array<double, 3>, int32_t> ids;
    std::vector<int32_t> remap(mesh.vertices.size());
    for (size_t k = 0; k < mesh.vertices.size(); ++k) {
      const auto& p = mesh.vertices[k];
      auto [it, fresh] = ids.emplace(std::array<double, 3>{p.x(), p.y(), p.z()}, static_cast<int32_t>(v_.size()));
      if (fresh) v_.push_back(p);
      remap[k] = it->second;
    }
    for (const auto& t : mesh.triangles) {
      std::array<int32_t, 3> w{remap[static_cast<size_t>(t[0])], remap[static_cast<size_t>(t[1])], remap[static_cast<size_t>(t[2])]};
      if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2]) continue;
      const Vector3d n = (v_[static_cast<size_t>(w[1])] - v_[static_cast<size_t>(w[0])]).cross(v_[static_cast<size_t>(w[2])] - v_[static_cast<size_t>(w[0])]);
      if (!(n.norm() > 0)) continue;
      t_.push_back(w);
      n_.push_back(n.normalized());
    }
    // Edges.
    std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> faces;
    for (size_t f = 0; f < t_.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int32_t a = t_[f][static_cast<size_t>(k)], b = t_[f][static_cast<size_t>((k + 1) % 3)];
        faces[{std::min(a, b), std::max(a, b)}].push_back(static_cast<int32_t>(f));
      }
    const double cosCrease = std::cos(creaseAngleDeg * M_PI / 180);
    for (const auto& [key, fs] : faces) {
      if (fs.size() != 2) {
        edges_.push_back({key.first, key.second, fs[0], -1, EdgeKind::kBorder});
        continue;
      }
      const Vector3d mid = 0.5 * (v_[static_cast<size_t>(key.first)] + v_[static_cast<size_t>(key.second)]);
      const Vector3d view = cam_.TowardViewer(mid);
      const double s0 = n_[static_cast<size_t>(fs[0])].dot(view), s1 = n_[static_cast<size_t>(fs[1])].dot(view);
      const double tiny = 1e-9;
      if ((s0 > tiny && s1 < -tiny) || (s0 < -tiny && s1 > tiny))
        edges_.push_back({key.first, key.second, fs[0], fs[1], EdgeKind::kSilhouette});
      else if (n_[static_cast<size_t>(fs[0])].dot(n_[static_cast<size_t>(fs[1])]) < cosCrease)
        edges_.push_back({key.first, key.second, fs[0], fs[1], EdgeKind::kCrease});
    }
    BinTriangles();
    SampleEdges();
  }

  const std::vector<Sample>& visible() const { return visible_; }
  int64_t samplesTotal() const { return total_; }
  size_t edgeCount(EdgeKind k) const {
    return static_cast<size_t>(std::count_if(edges_.begin(), edges_.end(), [&](const Edge& e) { return e.kind == k; }));
  }
  double scale() const { return scale_; }

  // Pixels holding a visible sample (1) on the camera's grid.
  std::vector<uint8_t> Mask() const {
    std::vector<uint8_t> m(static_cast<size_t>(cam_.nx) * cam_.ny, 0);
    for (const Sample& s : visible_) {
      const int i = static_cast<int>(std::floor(s.px)), j = static_cast<int>(std::floor(s.py));
      if (i >= 0 && j >= 0 && i < cam_.nx && j < cam_.ny) m[static_cast<size_t>(j) * cam_.nx + i] = 1;
    }
    return m;
  }

 private:
  static constexpr int kTile = 8;

  void BinTriangles() {
    Eigen::AlignedBox3d box;
    for (const auto& p : v_) box.extend(p);
    scale_ = box.isEmpty() ? 1 : box.diagonal().norm();
    tx_ = (cam_.nx + kTile - 1) / kTile;
    ty_ = (cam_.ny + kTile - 1) / kTile;
    bins_.assign(static_cast<size_t>(tx_) * ty_, {});
    for (size_t f = 0; f < t_.size(); ++f) {
      double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
      bool all = true;
      for (int k = 0; k < 3; ++k) {
        double px, py, d;
        if (!cam_.Project(v_[static_cast<size_t>(t_[f][static_cast<size_t>(k)])], px, py, d)) {
          all = false;
          break;
        }
        x0 = std::min(x0, px), x1 = std::max(x1, px), y0 = std::min(y0, py), y1 = std::max(y1, py);
      }
      // A triangle reaching behind the eye may cover anything on screen: every tile.
      const int i0 = all ? std::clamp(static_cast<int>(std::floor(x0)) / kTile - 1, 0, tx_ - 1) : 0;
      const int i1 = all ? std::clamp(static_cast<int>(std::floor(x1)) / kTile + 1, 0, tx_ - 1) : tx_ - 1;
      const int j0 = all ? std::clamp(static_cast<int>(std::floor(y0)) / kTile - 1, 0, ty_ - 1) : 0;
      const int j1 = all ? std::clamp(static_cast<int>(std::floor(y1)) / kTile + 1, 0, ty_ - 1) : ty_ - 1;
      if (all && (x1 < -kTile || y1 < -kTile || x0 > cam_.nx + kTile || y0 > cam_.ny + kTile)) continue;
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) bins_[static_cast<size_t>(j) * tx_ + i].push_back(static_cast<int32_t>(f));
    }
  }

  // Where the ray p + t·d meets triangle f (Möller–Trumbore), or −1.
  double HitT(size_t f, const Vector3d& p, const Vector3d& d) const {
    const Vector3d& a = v_[static_cast<size_t>(t_[f][0])];
    const Vector3d e1 = v_[static_cast<size_t>(t_[f][1])] - a, e2 = v_[static_cast<size_t>(t_[f][2])] - a;
    const Vector3d q = d.cross(e2);
    const double det = e1.dot(q);
    if (std::fabs(det) < 1e-300) return -1;
    const Vector3d s = p - a;
    const double u = s.dot(q) / det;
    if (u < 0 || u > 1) return -1;
    const Vector3d r = s.cross(e1);
    const double w = d.dot(r) / det;
    if (w < 0 || u + w > 1) return -1;
    return e2.dot(r) / det;
  }

  bool Visible(const Vector3d& p, double px, double py, const Edge& e) const {
    const int ti = static_cast<int>(std::floor(px)) / kTile, tj = static_cast<int>(std::floor(py)) / kTile;
    if (ti < 0 || tj < 0 || ti >= tx_ || tj >= ty_) return false;
    const Vector3d d = cam_.TowardViewer(p);
    const double tMin = 1e-7 * scale_;
    double tMax = INFINITY;
    if (cam_.perspective) tMax = (cam_.origin - p).norm();
    for (int32_t f : bins_[static_cast<size_t>(tj) * tx_ + ti]) {
      if (f == e.f0 || f == e.f1) continue;
      const double t = HitT(static_cast<size_t>(f), p, d);
      if (t > tMin && t < tMax) return false;  // between the sample and the viewer
    }
    return true;
  }

  void SampleEdges() {
    for (const Edge& e : edges_) {
      const Vector3d& a = v_[static_cast<size_t>(e.a)];
      const Vector3d& b = v_[static_cast<size_t>(e.b)];
      double ax, ay, ad, bx, by, bd;
      if (!cam_.Project(a, ax, ay, ad) || !cam_.Project(b, bx, by, bd)) continue;
      const int n = std::max(2, static_cast<int>(std::ceil(std::hypot(bx - ax, by - ay) / 0.25)) + 1);
      // Skip the very ends (shared with the faces around the vertex) by a hair.
      for (int k = 0; k < n; ++k) {
        const double t = (k + 0.5) / n;
        const Vector3d p = a + t * (b - a);
        double px, py, d;
        if (!cam_.Project(p, px, py, d)) continue;
        ++total_;
        if (Visible(p, px, py, e)) visible_.push_back({px, py, e.kind});
      }
    }
  }

  Camera cam_;
  std::vector<Vector3d> v_;
  std::vector<std::array<int32_t, 3>> t_;
  std::vector<Vector3d> n_;
  std::vector<Edge> edges_;
  std::vector<std::vector<int32_t>> bins_;
  int tx_ = 0, ty_ = 0;
  double scale_ = 1;
  std::vector<Sample> visible_;
  int64_t total_ = 0;
};

struct Score {
  double precision = 0, recall = 0;
  int64_t linePixels = 0, samples = 0;
};

// Precision: the share of line pixels within one pixel (Chebyshev) of a pixel holding a visible
// ground-truth sample; recall: the share of visible samples whose pixel has a line pixel within
// one pixel. `lines` is row-major on the camera's grid (non-zero: a line pixel).
inline Score Compare(const std::vector<uint8_t>& lines, const GroundTruth& gt, int nx, int ny) {
  const std::vector<uint8_t> truth = gt.Mask();
  auto near = [&](const std::vector<uint8_t>& m, int i, int j) {
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        const int a = i + di, b = j + dj;
        if (a >= 0 && b >= 0 && a < nx && b < ny && m[static_cast<size_t>(b) * nx + a]) return true;
      }
    return false;
  };
  Score s;
  int64_t good = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (lines[static_cast<size_t>(j) * nx + i]) {
        ++s.linePixels;
        good += near(truth, i, j);
      }
  int64_t found = 0;
  for (const Sample& v : gt.visible()) {
    ++s.samples;
    found += near(lines, static_cast<int>(std::floor(v.px)), static_cast<int>(std::floor(v.py)));
  }
  s.precision = s.linePixels ? static_cast<double>(good) / s.linePixels : 0;
  s.recall = s.samples ? static_cast<double>(found) / s.samples : 0;
  return s;
}

}  // namespace oracle
