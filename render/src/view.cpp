#include "render/view.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <map>
#include <numeric>

#include "gbuf/rasterize.h"

namespace render {

using Eigen::Vector3d;
using gbuf::ErrorCode;
using gbuf::Status;

namespace {

bool ParseNumber(std::string_view s, double& v) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size() && std::isfinite(v);
}

Status CheckFov(double fovDeg, const std::string& where) {
  if (!std::isfinite(fovDeg) || fovDeg < 0 || fovDeg >= 170)
    return {ErrorCode::kInvalidArgument, where + ": field of view must be 0 (orthographic) or in (0, 170) degrees, got " +
                                             std::to_string(fovDeg)};
  return {};
}

// The view frame from the direction toward the viewer and the world up: columns right, up, back.
// Exact for the axis-aligned named views (the products below are of 0s and 1s).
bool FrameFrom(const Vector3d& back, const Vector3d& upHint, Eigen::Matrix3d& R) {
  const Vector3d b = back.normalized();
  Vector3d r = upHint.cross(b);
  const double len = r.norm();
  if (!(len > 1e-9 * upHint.norm())) return false;
  r /= len;
  const Vector3d u = b.cross(r);
  R.col(0) = r;
  R.col(1) = u;
  R.col(2) = b;
  return true;
}

}  // namespace

const char* ViewKindName(ViewKind k) {
  switch (k) {
    case ViewKind::kTop: return "top";
    case ViewKind::kFront: return "front";
    case ViewKind::kSide: return "side";
    case ViewKind::kIso: return "iso";
    case ViewKind::kCamera: return "camera";
  }
  return "?";
}

gbuf::Expected<CameraSpec> ParseView(const std::string& text, double fovDeg) {
  CameraSpec c;
  GBUF_RETURN_IF_ERROR(CheckFov(fovDeg, "--fov"));
  c.fovDeg = fovDeg;
  if (text == "top") c.kind = ViewKind::kTop;
  else if (text == "front") c.kind = ViewKind::kFront;
  else if (text == "side") c.kind = ViewKind::kSide;
  else if (text == "iso") c.kind = ViewKind::kIso;
  else if (text.rfind("camera:", 0) == 0) {
    c.kind = ViewKind::kCamera;
    std::vector<double> v;
    std::string_view rest(text);
    rest.remove_prefix(7);
    size_t field = 0;
    while (true) {
      const size_t comma = rest.find(',');
      const std::string_view part = rest.substr(0, comma);
      double x = 0;
      if (!ParseNumber(part, x))
        return Status(ErrorCode::kInvalidArgument, "view '" + text + "': field " + std::to_string(field + 1) +
                                                       " ('" + std::string(part) + "') is not a finite number");
      v.push_back(x);
      ++field;
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
    if (v.size() != 6 && v.size() != 7)
      return Status(ErrorCode::kInvalidArgument, "view '" + text + "': expected camera:EX,EY,EZ,TX,TY,TZ[,FOV], got " +
                                                     std::to_string(v.size()) + " numbers");
    c.eye = Vector3d(v[0], v[1], v[2]);
    c.target = Vector3d(v[3], v[4], v[5]);
    if (v.size() == 7) {
      GBUF_RETURN_IF_ERROR(CheckFov(v[6], "view '" + text + "'"));
      c.fovDeg = v[6];
    }
    if ((c.eye - c.target).norm() == 0)
      return Status(ErrorCode::kInvalidArgument, "view '" + text + "': the eye is on the target");
  } else {
    return Status(ErrorCode::kInvalidArgument,
                  "unknown view '" + text + "' (top, front, side, iso or camera:EX,EY,EZ,TX,TY,TZ[,FOV])");
  }
  return c;
}

View TopView(const gbuf::Grid& grid) {
  View v;
  v.grid = grid;
  v.spec.kind = ViewKind::kTop;
  return v;
}

gbuf::Expected<View> FrameView(const CameraSpec& spec, const gbuf::Bbox3& bounds, int widthPx, int heightPx,
                               double marginFrac) {
  if (bounds.empty || !bounds.min.allFinite() || !bounds.max.allFinite())
    return Status(ErrorCode::kEmptyRegion, "nothing to frame: the part's bounds are empty or not finite");
  if (widthPx < 8 || widthPx > 16384 || heightPx < 0 || heightPx > 16384 || (heightPx > 0 && heightPx < 8))
    return Status(ErrorCode::kInvalidArgument, "picture size must be 8..16384 pixels, got " + std::to_string(widthPx) +
                                                   " x " + std::to_string(heightPx));
  if (!(marginFrac >= 0 && marginFrac < 1))
    return Status(ErrorCode::kInvalidArgument, "margin must be in [0, 1), got " + std::to_string(marginFrac));
  GBUF_RETURN_IF_ERROR(CheckFov(spec.fovDeg, "view"));
  View v;
  v.spec = spec;
  const Vector3d centre = 0.5 * (bounds.min + bounds.max);
  const double radius = std::max(0.5 * bounds.diagonal(), 1e-9 * (1 + centre.norm()));
  Vector3d back, up = spec.up;
  switch (spec.kind) {
    case ViewKind::kTop: back = Vector3d::UnitZ(), up = Vector3d::UnitY(); break;
    case ViewKind::kFront: back = -Vector3d::UnitY(); break;
    case ViewKind::kSide: back = Vector3d::UnitX(); break;
    case ViewKind::kIso: back = Vector3d(1, -1, 1); break;
    case ViewKind::kCamera: back = spec.eye - spec.target; break;
  }
  if (spec.kind != ViewKind::kTop && spec.kind != ViewKind::kCamera) up = Vector3d::UnitZ();
  Eigen::Matrix3d R;
  if (!FrameFrom(back, up, R))
    return Status(ErrorCode::kInvalidArgument, "the up direction lies along the view axis: no way to turn the picture upright");
  if (spec.kind == ViewKind::kTop) R = Eigen::Matrix3d::Identity();  // the tool-axis frame, exactly
  v.rays.R = R;
  const bool persp = spec.fovDeg > 0;
  v.rays.perspective = persp;
  if (persp) {
    const double half = 0.5 * spec.fovDeg * M_PI / 180;
    v.eye = spec.kind == ViewKind::kCamera ? spec.eye : Vector3d(centre + R.col(2) * (radius / std::sin(half)));
    v.rays.origin = v.eye;
    v.rays.nearMm = std::max(1e-6, 1e-4 * (v.eye - centre).norm());
  }
  // The projected box.
  double u0 = INFINITY, u1 = -INFINITY, w0 = INFINITY, w1 = -INFINITY;
  int behind = 0;
  for (int k = 0; k < 8; ++k) {
    const Vector3d p(k & 1 ? bounds.max.x() : bounds.min.x(), k & 2 ? bounds.max.y() : bounds.min.y(),
                     k & 4 ? bounds.max.z() : bounds.min.z());
    const Vector3d q = v.rays.ToView(p);
    double u = q.x(), w = q.y();
    if (persp) {
      if (!(q.z() < -v.rays.nearMm)) {
        ++behind;
        continue;
      }
      u = q.x() / -q.z();
      w = q.y() / -q.z();
    }
    u0 = std::min(u0, u), u1 = std::max(u1, u), w0 = std::min(w0, w), w1 = std::max(w1, w);
  }
  if (persp && spec.kind == ViewKind::kCamera) {
    // The camera's own field: the picture's height is the field of view.
    const double t = std::tan(0.5 * spec.fovDeg * M_PI / 180);
    const int H = heightPx > 0 ? heightPx : static_cast<int>(std::lround(widthPx * 0.75));
    const double h = 2 * t / H;
    v.grid = gbuf::Grid{-0.5 * widthPx * h, -t, h, widthPx, H};
    return v;
  }
  if (behind == 8) return Status(ErrorCode::kEmptyRegion, "the part lies behind the eye");
  if (behind > 0 && persp) {
    const double t = std::tan(0.5 * spec.fovDeg * M_PI / 180);
    u0 = std::min(u0, -t), u1 = std::max(u1, t), w0 = std::min(w0, -t), w1 = std::max(w1, t);
  }
  double du = u1 - u0, dw = w1 - w0;
  const double tiny = persp ? 1e-9 : 1e-9 * (1 + radius);
  du = std::max(du, tiny), dw = std::max(dw, tiny);
  const double pw = du * (1 + 2 * marginFrac), ph = dw * (1 + 2 * marginFrac);
  double h = pw / widthPx;
  int H = heightPx;
  if (H > 0) h = std::max(h, ph / H);
  else H = std::clamp(static_cast<int>(std::ceil(ph / h)), 8, 16384);
  const double uc = 0.5 * (u0 + u1), wc = 0.5 * (w0 + w1);
  v.grid = gbuf::Grid{uc - 0.5 * widthPx * h, wc - 0.5 * H * h, h, widthPx, H};
  return v;
}

// ---------------------------------------------------------------------------------------------
// Smooth patches.

namespace {

// Bit-identical vertices welded: each vertex's representative (the first of its coordinates in
// sorted order).
std::vector<int32_t> WeldIds(const gbuf::Mesh& mesh) {
  std::vector<int32_t> order(mesh.vertices.size());
  std::iota(order.begin(), order.end(), 0);
  auto less = [&](int32_t a, int32_t b) {
    const Vector3d &p = mesh.vertices[static_cast<size_t>(a)], &q = mesh.vertices[static_cast<size_t>(b)];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    return p.z() < q.z();
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int32_t> weld(mesh.vertices.size());
  for (size_t k = 0; k < order.size(); ++k)
    weld[static_cast<size_t>(order[k])] = (k > 0 && !less(order[k - 1], order[k])) ? weld[static_cast<size_t>(order[k - 1])] : order[k];
  return weld;
}

}  // namespace

std::vector<int32_t> SmoothPatches(const gbuf::Mesh& mesh, double angleDeg, int32_t* count) {
  const size_t nt = mesh.triangles.size();
  const std::vector<int32_t> weld = WeldIds(mesh);
  std::vector<Vector3d> normal(nt);
  std::vector<uint8_t> ok(nt, 0);
  for (size_t t = 0; t < nt; ++t) {
    const Vector3d n = (mesh.v(static_cast<int>(t), 1) - mesh.v(static_cast<int>(t), 0))
                           .cross(mesh.v(static_cast<int>(t), 2) - mesh.v(static_cast<int>(t), 0));
    const double len = n.norm();
    if (len > 0 && std::isfinite(len)) {
      normal[t] = n / len;
      ok[t] = 1;
    }
  }
  // Half-edges keyed by their welded ends.
  struct Half {
    int32_t a, b, tri;
  };
  std::vector<Half> halves;
  halves.reserve(3 * nt);
  for (size_t t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = weld[static_cast<size_t>(mesh.triangles[t][static_cast<size_t>(k)])];
      const int32_t b = weld[static_cast<size_t>(mesh.triangles[t][static_cast<size_t>((k + 1) % 3)])];
      if (a != b) halves.push_back({a, b, static_cast<int32_t>(t)});
    }
  auto key = [](const Half& h) { return std::make_pair(std::min(h.a, h.b), std::max(h.a, h.b)); };
  std::sort(halves.begin(), halves.end(), [&](const Half& x, const Half& y) {
    const auto kx = key(x), ky = key(y);
    return kx != ky ? kx < ky : x.tri < y.tri;
  });
  std::vector<int32_t> parent(nt);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t x) {
    while (parent[static_cast<size_t>(x)] != x) {
      parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
      x = parent[static_cast<size_t>(x)];
    }
    return x;
  };
  const double cosMax = std::cos(angleDeg * M_PI / 180);
  for (size_t k = 0; k < halves.size();) {
    size_t e = k + 1;
    while (e < halves.size() && key(halves[e]) == key(halves[k])) ++e;
    if (e - k == 2) {
      const Half &h0 = halves[k], &h1 = halves[k + 1];
      const size_t t0 = static_cast<size_t>(h0.tri), t1 = static_cast<size_t>(h1.tri);
      // Opposite traversal: a consistently wound manifold edge; the angle between the normals is
      // the bend of the surface there.
      if (h0.a == h1.b && h0.b == h1.a && ok[t0] && ok[t1] && normal[t0].dot(normal[t1]) > cosMax) {
        const int32_t r0 = find(h0.tri), r1 = find(h1.tri);
        if (r0 != r1) parent[static_cast<size_t>(std::max(r0, r1))] = std::min(r0, r1);
      }
    }
    k = e;
  }
  std::vector<int32_t> id(nt, -1), patch(nt);
  int32_t next = 0;
  for (size_t t = 0; t < nt; ++t) {
    const int32_t r = find(static_cast<int32_t>(t));
    if (id[static_cast<size_t>(r)] < 0) id[static_cast<size_t>(r)] = next++;
    patch[t] = id[static_cast<size_t>(r)];
  }
  if (count) *count = next;
  return patch;
}

// ---------------------------------------------------------------------------------------------
// Rendering.

namespace {

struct Part {
  gbuf::GBuffer gb;
  gbuf::Raster<int32_t> patch;
  gbuf::Raster<uint8_t> back;
  gbuf::Raster<gbuf::Normal3f> shade;  // empty: the normals
  std::vector<uint8_t> smooth;
  int64_t triangles = 0;
};

// Meshes: vertices mapped into the view frame once each (so shared edges stay shared and the
// rasterizer's watertight rule holds), then drawn along the view's −z.
gbuf::Expected<Part> RenderMeshView(const gbuf::Mesh& mesh, const View& view, int32_t id, const ViewOptions& opt) {
  const gbuf::ViewRays& rays = view.rays;
  Part part;
  for (const Vector3d& p : mesh.vertices)
    if (!p.allFinite()) return Status(ErrorCode::kNonFinite, "a mesh vertex is not finite");
  int32_t patches = 0;
  const std::vector<int32_t> patchOf = SmoothPatches(mesh, opt.smoothAngleDeg, &patches);
  part.smooth.assign(static_cast<size_t>(patches), 1);
  // Vertex normals per (welded vertex, patch): the area-weighted normals of the patch's triangles
  // around it (the cross product's length is twice the area).
  const std::vector<int32_t> weld = WeldIds(mesh);
  std::vector<std::array<int64_t, 3>> corners;  // (welded vertex, patch, triangle·3 + k)
  corners.reserve(3 * mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      corners.push_back({weld[static_cast<size_t>(mesh.triangles[t][static_cast<size_t>(k)])], patchOf[t], static_cast<int64_t>(3 * t + k)});
  std::sort(corners.begin(), corners.end());
  std::vector<Vector3d> cornerN(3 * mesh.triangles.size(), Vector3d::Zero());
  for (size_t a = 0; a < corners.size();) {
    size_t b = a;
    Vector3d sum = Vector3d::Zero();
    while (b < corners.size() && corners[b][0] == corners[a][0] && corners[b][1] == corners[a][1]) {
      const int t = static_cast<int>(corners[b][2] / 3);
      sum += (mesh.v(t, 1) - mesh.v(t, 0)).cross(mesh.v(t, 2) - mesh.v(t, 0));
      ++b;
    }
    const double len = sum.norm();
    const Vector3d n = len > 0 ? Vector3d(sum / len) : Vector3d::Zero();
    for (size_t c = a; c < b; ++c) cornerN[static_cast<size_t>(corners[c][2])] = n;
    a = b;
  }
  gbuf::Mesh vm;
  vm.vertices.reserve(mesh.vertices.size());
  for (const Vector3d& p : mesh.vertices) vm.vertices.push_back(rays.ToView(p));
  std::vector<int32_t> origin;  // drawn triangle -> mesh triangle
  if (!rays.perspective) {
    vm.triangles = mesh.triangles;
  } else {
    // Perspective: (x, y, z) -> (x/−z, y/−z, 1/−z). Planes stay planes and 1/distance is linear on
    // the screen, so the rasterizer's interpolation is exact and its max test keeps the nearest.
    // Triangles crossing the near plane are clipped there first (new vertices per edge, computed
    // from the edge's ends in index order so two triangles sharing the edge agree).
    const double zc = -rays.nearMm;
    const size_t nv = vm.vertices.size();
    std::vector<Vector3d> proj(nv);
    for (size_t k = 0; k < nv; ++k) {
      const Vector3d& q = vm.vertices[k];
      proj[k] = q.z() < zc ? Vector3d(q.x() / -q.z(), q.y() / -q.z(), 1 / -q.z()) : Vector3d::Zero();
    }
    gbuf::Mesh pm;
    pm.vertices = proj;
    std::map<std::pair<int32_t, int32_t>, int32_t> cut;
    auto cutVertex = [&](int32_t a, int32_t b) {
      const auto k = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = cut.find(k);
      if (it != cut.end()) return it->second;
      const Vector3d& p = vm.vertices[static_cast<size_t>(k.first)];
      const Vector3d& q = vm.vertices[static_cast<size_t>(k.second)];
      const double t = (zc - p.z()) / (q.z() - p.z());
      const Vector3d c = p + t * (q - p);
      pm.vertices.emplace_back(c.x() / -zc, c.y() / -zc, 1 / -zc);
      const int32_t idx = static_cast<int32_t>(pm.vertices.size() - 1);
      cut.emplace(k, idx);
      return idx;
    };
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& tri = mesh.triangles[t];
      bool in[3];
      int nin = 0;
      for (int k = 0; k < 3; ++k) nin += in[k] = vm.vertices[static_cast<size_t>(tri[static_cast<size_t>(k)])].z() < zc;
      if (nin == 0) continue;
      if (nin == 3) {
        pm.triangles.push_back(tri);
        origin.push_back(static_cast<int32_t>(t));
        continue;
      }
      // Sutherland–Hodgman against z < zc, keeping the winding.
      std::vector<int32_t> poly;
      for (int k = 0; k < 3; ++k) {
        const int32_t a = tri[static_cast<size_t>(k)], b = tri[static_cast<size_t>((k + 1) % 3)];
        const bool ia = in[k], ib = in[(k + 1) % 3];
        if (ia) poly.push_back(a);
        if (ia != ib) poly.push_back(cutVertex(a, b));
      }
      for (size_t k = 1; k + 1 < poly.size(); ++k) {
        pm.triangles.push_back({poly[0], poly[k], poly[k + 1]});
        origin.push_back(static_cast<int32_t>(t));
      }
    }
    vm = std::move(pm);
  }
  part.gb = gbuf::GBuffer::Empty(view.grid);
  gbuf::RenderOptions ro;
  ro.objectId = id;
  gbuf::RenderStats rs;
  gbuf::RenderMeshInto(vm, part.gb, ro, &rs);
  part.triangles = rs.trianglesDrawn;
  part.patch = gbuf::Raster<int32_t>(view.grid, gbuf::kNoObject);
  part.back = gbuf::Raster<uint8_t>(view.grid, 0);
  part.shade = gbuf::Raster<gbuf::Normal3f>(view.grid, gbuf::Normal3f{});
  // World normals per triangle, for perspective (the rasterizer's are of the projected triangles).
  std::vector<Vector3d> worldN;
  if (rays.perspective) {
    worldN.resize(mesh.triangles.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const Vector3d n = (mesh.v(static_cast<int>(t), 1) - mesh.v(static_cast<int>(t), 0))
                             .cross(mesh.v(static_cast<int>(t), 2) - mesh.v(static_cast<int>(t), 0));
      const double len = n.norm();
      worldN[t] = len > 0 ? Vector3d(rays.DirToView(n / len)) : Vector3d::Zero();
    }
  }
  const gbuf::Grid& g = view.grid;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      double& z = part.gb.depth.at(i, j);
      if (z == gbuf::kNoHit) continue;
      int32_t& f = part.gb.face.at(i, j);
      gbuf::Normal3f& n = part.gb.normal.at(i, j);
      Vector3d toViewer(0, 0, 1);
      if (rays.perspective) {
        z = -1 / z;
        f = origin[static_cast<size_t>(f)];
        const Vector3d& wn = worldN[static_cast<size_t>(f)];
        n = gbuf::Normal3f{static_cast<float>(wn.x()), static_cast<float>(wn.y()), static_cast<float>(wn.z())};
        toViewer = Vector3d(-g.cx(i), -g.cy(j), 1);
      }
      const bool backSide = n.x * toViewer.x() + n.y * toViewer.y() + n.z * toViewer.z() < 0;
      if (backSide) {
        n = gbuf::Normal3f{-n.x, -n.y, -n.z};
        part.back.at(i, j) = 1;
      }
      part.patch.at(i, j) = patchOf[static_cast<size_t>(f)];
      // The shading normal: barycentric weights of the pixel's surface point in its triangle.
      {
        const Vector3d w = rays.ToWorld(rays.ViewPoint(g.cx(i), g.cy(j), z));
        const Vector3d& A = mesh.v(f, 0);
        const Vector3d e1 = mesh.v(f, 1) - A, e2 = mesh.v(f, 2) - A, r = w - A;
        const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2), r1 = r.dot(e1), r2 = r.dot(e2);
        const double den = d11 * d22 - d12 * d12;
        double b1 = den > 0 ? (d22 * r1 - d12 * r2) / den : 0, b2 = den > 0 ? (d11 * r2 - d12 * r1) / den : 0;
        b1 = std::clamp(b1, 0.0, 1.0), b2 = std::clamp(b2, 0.0, 1.0 - b1);
        const size_t c0 = 3 * static_cast<size_t>(f);
        Vector3d sn = (1 - b1 - b2) * cornerN[c0] + b1 * cornerN[c0 + 1] + b2 * cornerN[c0 + 2];
        const double len = sn.norm();
        sn = len > 0 ? Vector3d(rays.DirToView(sn / len)) : Vector3d(n.x, n.y, n.z);
        if (backSide) sn = -sn;
        if (sn.dot(toViewer) < 0) sn = Vector3d(n.x, n.y, n.z);  // past the silhouette: the face's own
        part.shade.at(i, j) = gbuf::Normal3f{static_cast<float>(sn.x()), static_cast<float>(sn.y()), static_cast<float>(sn.z())};
      }
    }
  return part;
}

Part FromGBuffer(gbuf::GBuffer gb, const View& view, bool patchIsFace) {
  Part part;
  part.gb = std::move(gb);
  part.patch = gbuf::Raster<int32_t>(view.grid, gbuf::kNoObject);
  part.back = gbuf::Raster<uint8_t>(view.grid, 0);
  int32_t maxId = patchIsFace ? -1 : 0;
  for (int j = 0; j < view.grid.ny; ++j)
    for (int i = 0; i < view.grid.nx; ++i) {
      if (part.gb.depth.at(i, j) == gbuf::kNoHit) continue;
      const int32_t p = patchIsFace ? part.gb.face.at(i, j) : 0;
      part.patch.at(i, j) = p;
      maxId = std::max(maxId, p);
    }
  part.smooth.assign(static_cast<size_t>(maxId + 1), 0);
  return part;
}

}  // namespace

gbuf::Expected<ViewBuffer> RenderView(const std::vector<ViewObject>& objects, const View& view,
                                      const ViewOptions& opt, ViewStats* stats) {
  GBUF_RETURN_IF_ERROR(view.rays.Validate());
  GBUF_RETURN_IF_ERROR(view.grid.Validate(int64_t{1} << 28));
  ViewBuffer vb;
  vb.view = view;
  vb.gb = gbuf::GBuffer::Empty(view.grid);
  vb.patch = gbuf::Raster<int32_t>(view.grid, gbuf::kNoObject);
  vb.back = gbuf::Raster<uint8_t>(view.grid, 0);
  vb.shade = gbuf::Raster<gbuf::Normal3f>(view.grid, gbuf::Normal3f{});
  ViewStats st;
  st.pixels = view.grid.size();
  for (size_t k = 0; k < objects.size(); ++k) {
    const ViewObject& o = objects[k];
    const int parts = (o.mesh != nullptr) + (o.csg != nullptr) + (o.volume != nullptr);
    if (parts != 1)
      return Status(ErrorCode::kInvalidArgument, "view object " + std::to_string(k) + " must hold exactly one mesh, CSG tree or volume");
    Part part;
    if (o.mesh) {
      auto p = RenderMeshView(*o.mesh, view, o.id, opt);
      if (!p) return p.status();
      part = std::move(p).value();
    } else if (o.csg) {
      part = FromGBuffer(gbuf::RenderCsgView(*o.csg, view.rays, view.grid, o.id), view, true);
    } else {
      part = FromGBuffer(gbuf::RenderVolumeView(*o.volume, view.rays, view.grid, o.id), view, false);
    }
    st.triangles += part.triangles;
    const int32_t offset = static_cast<int32_t>(vb.smoothPatch.size());
    vb.smoothPatch.insert(vb.smoothPatch.end(), part.smooth.begin(), part.smooth.end());
    for (int j = 0; j < view.grid.ny; ++j)
      for (int i = 0; i < view.grid.nx; ++i) {
        const double z = part.gb.depth.at(i, j);
        if (z == gbuf::kNoHit || !(z > vb.gb.depth.at(i, j))) continue;
        vb.gb.depth.at(i, j) = z;
        vb.gb.normal.at(i, j) = part.gb.normal.at(i, j);
        vb.gb.object.at(i, j) = part.gb.object.at(i, j);
        vb.gb.face.at(i, j) = part.gb.face.at(i, j);
        vb.patch.at(i, j) = part.patch.at(i, j) + offset;
        vb.back.at(i, j) = part.back.at(i, j);
        vb.shade.at(i, j) = part.shade.empty() ? part.gb.normal.at(i, j) : part.shade.at(i, j);
      }
  }
  for (int j = 0; j < view.grid.ny; ++j)
    for (int i = 0; i < view.grid.nx; ++i) {
      st.pixelsHit += vb.hit(i, j);
      st.backPixels += vb.back.at(i, j);
    }
  st.patches = static_cast<int64_t>(vb.smoothPatch.size());
  if (stats) *stats = st;
  return vb;
}

ViewBuffer HeightFieldView(const gbuf::Raster<double>& z, double empty, int32_t objectId) {
  const gbuf::Grid& g = z.grid();
  ViewBuffer vb;
  vb.view = TopView(g);
  vb.gb = gbuf::GBuffer::Empty(g);
  vb.patch = gbuf::Raster<int32_t>(g, gbuf::kNoObject);
  vb.back = gbuf::Raster<uint8_t>(g, 0);
  vb.smoothPatch = {0};
  auto at = [&](int i, int j, double& v) {
    if (!g.contains(i, j)) return false;
    v = z.at(i, j);
    return v != empty && std::isfinite(v);
  };
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      double c;
      if (!at(i, j, c)) continue;
      // Central differences where both neighbours are hit, one-sided otherwise (mm per mm).
      auto slope = [&](int di, int dj) {
        double a, b;
        const bool ha = at(i - di, j - dj, a), hb = at(i + di, j + dj, b);
        if (ha && hb) return (b - a) / (2 * g.h);
        if (hb) return (b - c) / g.h;
        if (ha) return (c - a) / g.h;
        return 0.0;
      };
      const Vector3d n = Vector3d(-slope(1, 0), -slope(0, 1), 1).normalized();
      vb.gb.depth.at(i, j) = c;
      vb.gb.normal.at(i, j) = gbuf::Normal3f{static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())};
      vb.gb.object.at(i, j) = objectId;
      vb.gb.face.at(i, j) = 0;
      vb.patch.at(i, j) = 0;
    }
  return vb;
}

gbuf::Mesh HeightFieldMesh(const gbuf::Raster<double>& z, double empty, double floorZ, int maxCells) {
  const gbuf::Grid& g = z.grid();
  gbuf::Mesh m;
  if (g.empty()) return m;
  const int step = std::max(1, static_cast<int>(std::ceil(std::max(g.nx, g.ny) / static_cast<double>(std::max(1, maxCells)))));
  const int nx = (g.nx - 1) / step + 1, ny = (g.ny - 1) / step + 1;
  std::vector<int32_t> top(static_cast<size_t>(nx) * ny, -1), bottom(static_cast<size_t>(nx) * ny, -1);
  auto idx = [&](int a, int b) { return static_cast<size_t>(b) * nx + a; };
  for (int b = 0; b < ny; ++b)
    for (int a = 0; a < nx; ++a) {
      const double v = z.at(a * step, b * step);
      if (v == empty || !std::isfinite(v)) continue;
      top[idx(a, b)] = static_cast<int32_t>(m.vertices.size());
      m.vertices.emplace_back(g.cx(a * step), g.cy(b * step), v);
    }
  auto low = [&](int a, int b) {
    int32_t& k = bottom[idx(a, b)];
    if (k < 0) {
      k = static_cast<int32_t>(m.vertices.size());
      m.vertices.emplace_back(g.cx(a * step), g.cy(b * step), floorZ);
    }
    return k;
  };
  auto cell = [&](int a, int b) {
    return a >= 0 && b >= 0 && a + 1 < nx && b + 1 < ny && top[idx(a, b)] >= 0 && top[idx(a + 1, b)] >= 0 &&
           top[idx(a, b + 1)] >= 0 && top[idx(a + 1, b + 1)] >= 0;
  };
  for (int b = 0; b + 1 < ny; ++b)
    for (int a = 0; a + 1 < nx; ++a) {
      if (!cell(a, b)) continue;
      const int32_t p00 = top[idx(a, b)], p10 = top[idx(a + 1, b)], p01 = top[idx(a, b + 1)], p11 = top[idx(a + 1, b + 1)];
      m.triangles.push_back({p00, p10, p11});
      m.triangles.push_back({p00, p11, p01});
      // Walls where the neighbouring cell is not part of the surface (outward: away from this cell).
      auto wall = [&](int a0, int b0, int a1, int b1) {  // edge from corner 0 to corner 1, this cell on its left
        const int32_t t0 = top[idx(a0, b0)], t1 = top[idx(a1, b1)];
        m.triangles.push_back({t1, t0, low(a0, b0)});
        m.triangles.push_back({t1, low(a0, b0), low(a1, b1)});
      };
      if (!cell(a, b - 1)) wall(a, b, a + 1, b);
      if (!cell(a + 1, b)) wall(a + 1, b, a + 1, b + 1);
      if (!cell(a, b + 1)) wall(a + 1, b + 1, a, b + 1);
      if (!cell(a - 1, b)) wall(a, b + 1, a, b);
    }
  return m;
}

}  // namespace render
