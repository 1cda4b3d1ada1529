#include "render/exact_render.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "camera_frame.h"

namespace render {

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// One point light's first pass: the pieces of triangles hidden from it, as convex polygons in
// the eye's camera pixels, bucketed by camera pixel.
struct HiddenSet {
  struct Poly {
    int64_t first = 0;
    int32_t count = 0;
    int32_t tri = -1;  // SceneGeometry triangle
    double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  };
  std::vector<Vec2> points;
  std::vector<Poly> polys;
  std::vector<int64_t> cellStart;  // width · height + 1
  std::vector<int32_t> cellItems;
};

// Keeps the part of a 3-D polygon in front of the camera's near plane.
void ClipToFront(const CameraFrame& cam, std::vector<Vec3>& poly, std::vector<Vec3>& tmp) {
  tmp.clear();
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    const Vec3& p = poly[i];
    const Vec3& q = poly[(i + 1) % n];
    const double zp = cam.Forward(p) - cam.nearDist, zq = cam.Forward(q) - cam.nearDist;
    if (zp > 0) tmp.push_back(p);
    if ((zp > 0) != (zq > 0)) tmp.push_back(p + (zp / (zp - zq)) * (q - p));
  }
  poly.swap(tmp);
}

int AutoShadowResolution(const Camera& c) {
  // The light's windows only bound the work per cell (any resolution gives the same shadows):
  // about the eye's, so a hidden piece maps to a few eye pixels.
  return std::clamp(std::max(c.width, c.height) / 2, 64, 1024);
}

// The tent filter's weight factors on one half of a pixel: (1 − |t − centre|) for the
// neighbours −1, 0, +1, as α + β·t in local coordinates t ∈ [0, 1].
constexpr double kTentA[2][3] = {{0.5, 0.5, 0.0}, {0.0, 1.5, -0.5}};
constexpr double kTentB[2][3] = {{-1.0, 1.0, 0.0}, {0.0, -1.0, 1.0}};

struct Scratch {
  std::vector<Vec2> a, b, c, d, poly, mapped;
  std::vector<CellPart> parts;
  std::vector<Vec2> partPoints, s1, s2;
  std::vector<int32_t> ids;
  struct Cut {
    size_t light;
    int64_t first;
    int32_t count;
  };
  std::vector<Cut> cuts;
  std::vector<Vec2> cutPoints;
  ShadeScratch shade;
  ShadeStats stats;
  int64_t shaded = 0, overlaps = 0, texelParts = 0;
  explicit Scratch(int32_t triangles) : shade(triangles) {}
};

// A pixel's colour from the sum of its fragments' shading (colour v, filter mass covered): the
// background fills the rest of the filter's mass `total` (1 for the box filter; the tent's integral
// inside the frame, less at its edges). Both shading paths resolve here, so they write the same
// floats (x / 1 is exact).
inline void ResolvePixel(const double v[3], double mass, double total, const Rgb& bg, float* out) {
  const double rest = std::max(0.0, total - mass);
  for (int c = 0; c < 3; ++c) out[c] = static_cast<float>((v[c] + bg[c] * rest) / total);
}

// One band's scan counts added to the frame's: the input counts are the scene's, the same in every
// band; fragments are the caller's to count (the tent scans the rows beside a band again).
void AddBandScan(XsStats& frame, const XsStats& band) {
  frame.triangles = band.triangles;
  frame.degenerate = band.degenerate;
  frame.cells += band.cells;
  frame.sharedCells += band.sharedCells;
  frame.slabs += band.slabs;
  frame.crossings += band.crossings;
  frame.splits += band.splits;
  frame.pieces += band.pieces;
}

// The shading threads' counts added to the render's.
void AddShadeCounts(ExactStats& st, const tbb::enumerable_thread_specific<Scratch>& scratch) {
  for (const Scratch& sc : scratch) {
    st.shade.Add(sc.stats);
    st.shaded += sc.shaded;
    st.shadowOverlaps += sc.overlaps;
    st.texelParts += sc.texelParts;
  }
}

}  // namespace

struct ExactRenderer::Impl {
  std::vector<Material> materials;  // per object
  RenderSettings settings;
  Camera camera;
  std::unique_ptr<Shader> shader;
  CameraFrame cam;
  ProjectedScene eye;
  std::vector<size_t> pointLights;
  std::vector<HiddenSet> hidden;
  gbuf::Bbox3 box;
  // Whether shading reads the visible pieces themselves (the tent filter, a texture on a
  // camera-visible object, cuts by point-light shadows) or only each fragment's area and centroid.
  bool needPieces = true;

  // Window pixel ↔ camera pixel.
  static Vec2 ToCamera(const FrameWindow& w, Vec2 p) { return {p.x / w.scale + w.origin.x, p.y / w.scale + w.origin.y}; }
  static Vec2 ToWindow(const FrameWindow& w, Vec2 p) { return {(p.x - w.origin.x) * w.scale, (p.y - w.origin.y) * w.scale}; }

  void BuildHidden(size_t li, ExactStats& st);
  void Weights(const Vec2* p, int n, int px, int py, bool tent, double w[9], Scratch& s) const;
  void HiddenParts(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment& f, int px, int py,
                   int32_t tri, Scratch& s) const;
  void ShadeFragment(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment& f, int px, int py,
                     uint64_t seed, bool tent, double* acc, Scratch& s) const;
  // The one shading routine of both paths: window pixel (px, py)'s n fragments `fr` (in scan
  // order) in a frame `width` pixels wide; fragment i adds its (r, g, b, mass), or the tent's nine
  // of them, at acc + i · accStep. The streamed path passes accStep 0 (one running sum per pixel),
  // the buffered one a slot per fragment that its resolve pass sums. Each fragment's seed is its
  // (pixel, index in the pixel), the same on both paths.
  void ShadePixel(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment* fr, int64_t n, int px, int py,
                  int width, bool tent, double* acc, size_t accStep, Scratch& s) const;
};

ExactRenderer::ExactRenderer() : impl_(std::make_unique<Impl>()) {}
ExactRenderer::~ExactRenderer() = default;
const std::vector<int32_t>& ExactRenderer::source() const { return impl_->eye.source; }
const Shader& ExactRenderer::shader() const { return *impl_->shader; }
int ExactRenderer::width() const { return impl_->cam.width; }
int ExactRenderer::height() const { return impl_->cam.height; }

void ExactRenderer::Impl::BuildHidden(size_t li, ExactStats& st) {
  const SceneGeometry& g = shader->geometry();
  const Vec3 L = shader->lightPosition(li);
  const double nearDist = 1e-6 * std::max(box.diagonal(), (box.max - L).norm());
  const int res = settings.shadowResolution > 0 ? settings.shadowResolution : AutoShadowResolution(camera);
  HiddenSet hs;
  for (int face = 0; face < 6; ++face) {
    const CameraFrame lc = MakeCubeFace(L, face, res, nearDist);
    const ProjectedScene ps = ProjectScene(g, materials.size(), lc, {});
    if (ps.xs.triangles.empty()) continue;
    XsOptions xo;
    xo.recordHidden = true;
    XsStats xst;
    const CrossScanBuffer b = CrossScan(ps.xs, xo, &xst);
    // Map every hidden piece onto its triangle's plane (the ray from the light) and into the eye.
    std::vector<std::vector<Vec2>> out(b.hidden.size());
    std::vector<int32_t> tri(b.hidden.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, b.hidden.size()), [&](const tbb::blocked_range<size_t>& r) {
      std::vector<Vec3> poly, tmp;
      std::vector<Vec2> flat;
      for (size_t i = r.begin(); i != r.end(); ++i) {
        const XsPiece& hp = b.hidden[i];
        const int32_t t = ps.source[static_cast<size_t>(hp.triangle)];
        tri[i] = t;
        const Vec3& n = g.normals[static_cast<size_t>(t)];
        const Vec3& p0 = g.v(t, 0);
        poly.clear();
        for (int k = 0; k < hp.count; ++k) {
          const Vec2& q = b.points[static_cast<size_t>(hp.first + k)];
          poly.push_back(lc.PixelOnPlane(q.x, q.y, n, p0));
        }
        bool front = true;
        for (const Vec3& p : poly) front = front && cam.InFront(p);
        if (!front) ClipToFront(cam, poly, tmp);
        if (poly.size() < 3) continue;
        flat.clear();
        for (const Vec3& p : poly) flat.push_back(cam.ToPixel(p));
        ConvexHull(flat.data(), static_cast<int>(flat.size()), out[i]);
      }
    });
    for (size_t i = 0; i < out.size(); ++i) {
      if (out[i].size() < 3) continue;
      HiddenSet::Poly p;
      p.first = static_cast<int64_t>(hs.points.size());
      p.count = static_cast<int32_t>(out[i].size());
      p.tri = tri[i];
      p.x0 = p.y0 = std::numeric_limits<double>::infinity();
      p.x1 = p.y1 = -p.x0;
      for (const Vec2& q : out[i]) {
        p.x0 = std::min(p.x0, q.x);
        p.x1 = std::max(p.x1, q.x);
        p.y0 = std::min(p.y0, q.y);
        p.y1 = std::max(p.y1, q.y);
      }
      hs.points.insert(hs.points.end(), out[i].begin(), out[i].end());
      hs.polys.push_back(p);
    }
  }
  // Bucket by camera pixel (bounding box; only the eye's window).
  const int W = cam.width, H = cam.height;
  hs.cellStart.assign(static_cast<size_t>(W) * H + 1, 0);
  auto range = [&](const HiddenSet::Poly& p, int& i0, int& i1, int& j0, int& j1) {
    i0 = static_cast<int>(std::clamp(std::floor(p.x0), 0.0, static_cast<double>(W)));
    i1 = static_cast<int>(std::clamp(std::floor(p.x1), -1.0, static_cast<double>(W - 1)));
    j0 = static_cast<int>(std::clamp(std::floor(p.y0), 0.0, static_cast<double>(H)));
    j1 = static_cast<int>(std::clamp(std::floor(p.y1), -1.0, static_cast<double>(H - 1)));
  };
  for (const HiddenSet::Poly& p : hs.polys) {
    int i0, i1, j0, j1;
    range(p, i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) ++hs.cellStart[static_cast<size_t>(j) * W + i + 1];
  }
  for (size_t k = 0; k + 1 < hs.cellStart.size(); ++k) hs.cellStart[k + 1] += hs.cellStart[k];
  hs.cellItems.resize(static_cast<size_t>(hs.cellStart.back()));
  std::vector<int64_t> fill(hs.cellStart.begin(), hs.cellStart.end() - 1);
  for (size_t k = 0; k < hs.polys.size(); ++k) {
    int i0, i1, j0, j1;
    range(hs.polys[k], i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) hs.cellItems[static_cast<size_t>(fill[static_cast<size_t>(j) * W + i]++)] = static_cast<int32_t>(k);
  }
  st.hiddenPieces += static_cast<int64_t>(hs.polys.size());
  hidden.push_back(std::move(hs));
}

gbuf::Expected<std::unique_ptr<ExactRenderer>> ExactRenderer::Create(const Scene& scene, ExactStats* stats) {
  GBUF_RETURN_IF_ERROR(ValidateScene(scene));
  ExactStats st;
  const auto t0 = Clock::now();
  auto r = std::unique_ptr<ExactRenderer>(new ExactRenderer());
  Impl& im = *r->impl_;
  auto sh = Shader::Create(scene, scene.settings.useBuffer);
  if (!sh) return sh.status();
  im.shader = std::move(sh.value());
  for (const Object& o : scene.objects) im.materials.push_back(o.material);
  im.settings = scene.settings;
  im.camera = scene.camera;
  const SceneGeometry& g = im.shader->geometry();
  for (const Vec3& v : g.vertices) im.box.Add(v);
  im.cam = MakeCamera(scene.camera, im.box);
  std::vector<uint8_t> include(static_cast<size_t>(g.size()), 0);
  for (int32_t t = 0; t < g.size(); ++t)
    include[static_cast<size_t>(t)] = scene.objects[static_cast<size_t>(g.object[static_cast<size_t>(t)])].cameraVisible ? 1 : 0;
  im.eye = ProjectScene(g, scene.objects.size(), im.cam, include);
  st.culled = im.eye.culled;
  st.prepareSeconds = Since(t0);
  const auto t1 = Clock::now();
  // Constant materials ignore light: a scene of them only needs no light view at all.
  bool lit = false;
  for (const Object& o : scene.objects) lit = lit || o.material.kind != MaterialKind::kConstant;
  for (size_t li = 0; li < scene.lights.size(); ++li)
    if (lit && scene.lights[li].type == LightType::kPoint) {
      im.pointLights.push_back(li);
      im.BuildHidden(li, st);
    }
  st.lightSeconds = Since(t1);
  bool textured = false;
  for (const Object& o : scene.objects) textured = textured || (o.cameraVisible && o.material.texture);
  im.needPieces = im.settings.filter == PixelFilter::kTent || textured || !im.hidden.empty();
  if (stats) *stats = st;
  return r;
}

CrossScanBuffer ExactRenderer::Scan(int rowBegin, int rowEnd, XsStats* stats) const {
  XsOptions o;
  o.rowBegin = rowBegin;
  o.rowEnd = rowEnd;
  return CrossScan(impl_->eye.xs, o, stats);
}

// Filter weights of a polygon inside output pixel (px, py): box → w[4] = area; tent → w[k] =
// ∫ (1 − |x − cx|)(1 − |y − cy|) over it for the 3 × 3 neighbours (k = (dy + 1)·3 + dx + 1).
void ExactRenderer::Impl::Weights(const Vec2* p, int n, int px, int py, bool tent, double w[9], Scratch& s) const {
  for (int k = 0; k < 9; ++k) w[k] = 0;
  if (!tent) {
    w[4] = PolygonArea(p, n);
    return;
  }
  const Vec2 o{static_cast<double>(px), static_cast<double>(py)};
  s.a.assign(p, p + n);
  for (int hx = 0; hx < 2; ++hx) {
    // hx 0: x ≤ px + 0.5, 1: x ≥ px + 0.5
    if (hx == 0) {
      ClipHalfPlane(s.a, -1, 0, px + 0.5, s.b);
    } else {
      ClipHalfPlane(s.a, 1, 0, -(px + 0.5), s.b);
    }
    if (s.b.size() < 3) continue;
    for (int hy = 0; hy < 2; ++hy) {
      if (hy == 0) {
        ClipHalfPlane(s.b, 0, -1, py + 0.5, s.c);
      } else {
        ClipHalfPlane(s.b, 0, 1, -(py + 0.5), s.c);
      }
      if (s.c.size() < 3) continue;
      double m[4];
      PolygonBilinearMoments(s.c.data(), static_cast<int>(s.c.size()), o, m);
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          const double ax = kTentA[hx][i], bx = kTentB[hx][i], ay = kTentA[hy][j], by = kTentB[hy][j];
          w[j * 3 + i] += ax * ay * m[0] + bx * ay * m[1] + ax * by * m[2] + bx * by * m[3];
        }
    }
  }
}

// The parts of fragment f hidden from each point light: intersections of its pieces with the
// hidden pieces of its own triangle, in window pixels (into s.cuts / s.cutPoints).
void ExactRenderer::Impl::HiddenParts(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment& f, int px,
                                      int py, int32_t tri, Scratch& s) const {
  s.cuts.clear();
  s.cutPoints.clear();
  const Vec2 c0 = ToCamera(win, {static_cast<double>(px), static_cast<double>(py)});
  const Vec2 c1 = ToCamera(win, {px + 1.0, py + 1.0});
  const int W = cam.width, H = cam.height;
  const int i0 = std::max(0, static_cast<int>(std::floor(c0.x))), i1 = std::min(W - 1, static_cast<int>(std::ceil(c1.x)) - 1);
  const int j0 = std::max(0, static_cast<int>(std::floor(c0.y))), j1 = std::min(H - 1, static_cast<int>(std::ceil(c1.y)) - 1);
  for (size_t l = 0; l < hidden.size(); ++l) {
    const HiddenSet& hs = hidden[l];
    s.ids.clear();
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const size_t cell = static_cast<size_t>(j) * W + i;
        for (int64_t k = hs.cellStart[cell]; k < hs.cellStart[cell + 1]; ++k) {
          const int32_t id = hs.cellItems[static_cast<size_t>(k)];
          if (hs.polys[static_cast<size_t>(id)].tri == tri) s.ids.push_back(id);
        }
      }
    if (s.ids.empty()) continue;
    if (i1 > i0 || j1 > j0) {
      std::sort(s.ids.begin(), s.ids.end());
      s.ids.erase(std::unique(s.ids.begin(), s.ids.end()), s.ids.end());
    }
    for (const int32_t id : s.ids) {
      const HiddenSet::Poly& hp = hs.polys[static_cast<size_t>(id)];
      s.mapped.resize(static_cast<size_t>(hp.count));
      for (int k = 0; k < hp.count; ++k) s.mapped[static_cast<size_t>(k)] = ToWindow(win, hs.points[static_cast<size_t>(hp.first + k)]);
      for (int64_t pi = 0; pi < f.pieceCount; ++pi) {
        const XsPiece& pc = buf.pieces[static_cast<size_t>(f.firstPiece + pi)];
        IntersectConvex(buf.points.data() + pc.first, pc.count, s.mapped.data(), hp.count, s.poly, s.d);
        if (s.poly.size() < 3 || !(PolygonArea(s.poly.data(), static_cast<int>(s.poly.size())) > 0)) continue;
        s.cuts.push_back({l, static_cast<int64_t>(s.cutPoints.size()), static_cast<int32_t>(s.poly.size())});
        s.cutPoints.insert(s.cutPoints.end(), s.poly.begin(), s.poly.end());
        ++s.overlaps;
      }
    }
  }
}

void ExactRenderer::Impl::ShadeFragment(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment& f, int px,
                                        int py, uint64_t seed, bool tent, double* acc, Scratch& s) const {
  const SceneGeometry& g = shader->geometry();
  const int32_t t = eye.source[static_cast<size_t>(f.triangle)];
  const Material& m = materials[static_cast<size_t>(g.object[static_cast<size_t>(t)])];
  const Vec3& n = g.normals[static_cast<size_t>(t)];
  const Vec3& A = g.v(t, 0);
  auto pointAt = [&](Vec2 w, ShadePoint& q, Vec3& toViewer) {
    const Vec2 c = ToCamera(win, w);
    Vec3 o, d;
    cam.PixelRay(c.x, c.y, o, d);
    const double den = n.dot(d);
    if (den == 0) return false;
    q.p = o + (n.dot(A - o) / den) * d;
    q.n = den < 0 ? n : Vec3(-n);
    q.ownTriangle = t;
    toViewer = -d;
    return true;
  };
  double w[9];
  // np 0 with the box filter: the whole fragment (its area, the sum of its pieces').
  auto add = [&](const Vec2* p, int np, const Rgb& colour, bool mass) {
    if (np == 0 && !tent) {
      acc[0] += colour[0] * f.area;
      acc[1] += colour[1] * f.area;
      acc[2] += colour[2] * f.area;
      if (mass) acc[3] += f.area;
      return;
    }
    Weights(p, np, px, py, tent, w, s);
    for (int k = 0; k < 9; ++k) {
      if (w[k] == 0) continue;
      const int o = 4 * (tent ? k : 0);  // the box keeps one slot
      acc[o] += colour[0] * w[k];
      acc[o + 1] += colour[1] * w[k];
      acc[o + 2] += colour[2] * w[k];
      if (mass) acc[o + 3] += w[k];
    }
  };
  ShadePoint q;
  Vec3 toViewer;
  if (!pointAt(f.centroid, q, toViewer)) {  // seen exactly edge-on: the background shows
    if (!tent) {
      add(nullptr, 0, settings.background, true);
      return;
    }
    for (int64_t pi = 0; pi < f.pieceCount; ++pi) {
      const XsPiece& pc = buf.pieces[static_cast<size_t>(f.firstPiece + pi)];
      add(buf.points.data() + pc.first, pc.count, settings.background, true);
    }
    return;
  }
  ++s.shaded;
  const bool constant = m.kind == MaterialKind::kConstant;
  const bool spec = m.HasSpecular();
  Rgb D(0, 0, 0), S(0, 0, 0);
  // Per point light with hidden parts: its terms (weighted over the lit part only).
  struct Neg {
    size_t light;
    Rgb D, S;
  };
  Neg negs[16];
  int nNeg = 0;
  std::vector<Neg> moreNegs;
  if (constant) {
    D = Rgb(1, 1, 1);
  } else {
    if (!hidden.empty()) HiddenParts(buf, win, f, px, py, t, s);
    size_t pointIdx = 0;
    for (size_t li = 0; li < shader->lightCount(); ++li) {
      const bool point = shader->lightType(li) == LightType::kPoint;
      if (!point) {
        const Shader::LightTerms lt = shader->ShadeLight(li, q, toViewer, m, settings.mode, settings.samples,
                                                         seed * 0x9e3779b97f4a7c15ull + li, s.shade, &s.stats);
        D += lt.diffuse;
        S += lt.specular;
        continue;
      }
      const size_t pl = pointIdx++;
      double ha = 0, hx = 0, hy = 0;
      for (const Scratch::Cut& c : s.cuts) {
        if (c.light != pl) continue;
        double a, mx, my;
        PolygonMoments(s.cutPoints.data() + c.first, c.count, a, mx, my);
        ha += a;
        hx += mx;
        hy += my;
      }
      const double lit = f.area - ha;
      if (!(lit > 1e-12 * f.area)) continue;  // hidden all over (to 1e-12 of the fragment)
      ShadePoint ql = q;
      Vec3 tv = toViewer;
      if (ha > 0) pointAt({(f.area * f.centroid.x - hx) / lit, (f.area * f.centroid.y - hy) / lit}, ql, tv);
      const Shader::LightTerms lt = shader->ShadeLight(li, ql, tv, m, settings.mode, settings.samples, 0, s.shade,
                                                       &s.stats, /*occlusion=*/false);
      D += lt.diffuse;
      S += lt.specular;
      if (ha > 0) {
        const Neg ng{pl, lt.diffuse, lt.specular};
        if (nNeg < 16) {
          negs[nNeg++] = ng;
        } else {
          moreNegs.push_back(ng);
        }
      }
    }
  }
  const Rgb albedo = constant ? m.constant : m.diffuse;
  const Rgb ks = spec ? m.specular : Rgb(0, 0, 0);
  const Texture* tex = m.texture.get();
  // Texture map of this triangle: screen ↔ barycentric ↔ (u, v) ↔ texel coordinates.
  const Vec3 e1 = g.v(t, 1) - A, e2 = g.v(t, 2) - A;
  const std::array<Vec2, 3>& uv = g.uv[static_cast<size_t>(t)];
  const double m00 = uv[1].x - uv[0].x, m01 = uv[2].x - uv[0].x, m10 = uv[1].y - uv[0].y, m11 = uv[2].y - uv[0].y;
  const double det = m00 * m11 - m01 * m10;
  const double g00 = e1.dot(e1), g01 = e1.dot(e2), g11 = e2.dot(e2), gdet = g00 * g11 - g01 * g01;
  const bool mapped = tex && std::isfinite(det) && std::fabs(det) > 1e-300 && gdet > 0;
  Rgb flatTexel(1, 1, 1);
  auto toTexel = [&](Vec2 wpt) {
    const Vec2 c = ToCamera(win, wpt);
    const Vec3 P = cam.PixelOnPlane(c.x, c.y, n, A) - A;
    const double b1 = P.dot(e1), b2 = P.dot(e2);
    const double bs = (g11 * b1 - g01 * b2) / gdet, bt = (g00 * b2 - g01 * b1) / gdet;
    const double u = uv[0].x + bs * m00 + bt * m01, v = uv[0].y + bs * m10 + bt * m11;
    return Vec2{u * tex->width, (1 - v) * tex->height};
  };
  auto fromTexel = [&](Vec2 tp) {
    const double du = tp.x / tex->width - uv[0].x, dv = (1 - tp.y / tex->height) - uv[0].y;
    const double bs = (m11 * du - m01 * dv) / det, bt = (m00 * dv - m10 * du) / det;
    return ToWindow(win, cam.ToPixel(A + bs * e1 + bt * e2));
  };
  if (tex && !mapped) {  // collinear (u, v): the texel at the centroid all over
    const Vec2 c = ToCamera(win, f.centroid);
    const Vec3 P = cam.PixelOnPlane(c.x, c.y, n, A) - A;
    double bs = 0, bt = 0;
    if (gdet > 0) {
      bs = (g11 * P.dot(e1) - g01 * P.dot(e2)) / gdet;
      bt = (g00 * P.dot(e2) - g01 * P.dot(e1)) / gdet;
    }
    flatTexel = tex->At(uv[0].x + bs * m00 + bt * m01, uv[0].y + bs * m10 + bt * m11);
  }
  // Integrates colour = albedo ⊙ texel ⊙ dD + ks ⊙ dS over a polygon (sign folded into dD, dS).
  auto integrate = [&](const Vec2* p, int np, const Rgb& dD, const Rgb& dS, bool mass) {
    if (!mapped) {
      add(p, np, albedo * flatTexel * dD + ks * dS, mass);
      return;
    }
    if (mass) {
      Weights(p, np, px, py, tent, w, s);
      for (int k = 0; k < 9; ++k) acc[4 * (tent ? k : 0) + 3] += w[k];
    }
    s.poly.resize(static_cast<size_t>(np));
    for (int i = 0; i < np; ++i) s.poly[static_cast<size_t>(i)] = toTexel(p[i]);
    if (PolygonArea(s.poly.data(), np) < 0) std::reverse(s.poly.begin(), s.poly.end());
    s.parts.clear();
    s.partPoints.clear();
    SplitToCells(s.poly.data(), np, s.parts, s.partPoints, s.s1, s.s2);
    for (const CellPart& cp : s.parts) {
      ++s.texelParts;
      s.mapped.resize(static_cast<size_t>(cp.count));
      for (int i = 0; i < cp.count; ++i) s.mapped[static_cast<size_t>(i)] = fromTexel(s.partPoints[static_cast<size_t>(cp.first + i)]);
      if (PolygonArea(s.mapped.data(), cp.count) < 0) std::reverse(s.mapped.begin(), s.mapped.end());
      add(s.mapped.data(), cp.count, albedo * tex->Texel(cp.ix, cp.iy) * dD + ks * dS, false);
    }
  };
  if (!tent && !mapped) {
    add(nullptr, 0, albedo * flatTexel * D + ks * S, true);
  } else {
    for (int64_t pi = 0; pi < f.pieceCount; ++pi) {
      const XsPiece& pc = buf.pieces[static_cast<size_t>(f.firstPiece + pi)];
      integrate(buf.points.data() + pc.first, pc.count, D, S, true);
    }
  }
  for (int k = 0; k < nNeg + static_cast<int>(moreNegs.size()); ++k) {
    const Neg& ng = k < nNeg ? negs[k] : moreNegs[static_cast<size_t>(k - nNeg)];
    for (const Scratch::Cut& c : s.cuts)
      if (c.light == ng.light) integrate(s.cutPoints.data() + c.first, c.count, -ng.D, -ng.S, false);
  }
}

void ExactRenderer::Impl::ShadePixel(const CrossScanBuffer& buf, const FrameWindow& win, const XsFragment* fr, int64_t n,
                                     int px, int py, int width, bool tent, double* acc, size_t accStep, Scratch& s) const {
  for (int64_t i = 0; i < n; ++i) {
    const uint64_t seed = (static_cast<uint64_t>(py) * static_cast<uint64_t>(width) + static_cast<uint64_t>(px)) * 64u +
                          static_cast<uint64_t>(i);
    ShadeFragment(buf, win, fr[i], px, py, seed, tent, acc + static_cast<size_t>(i) * accStep, s);
  }
}

Image ExactRenderer::Shade(const CrossScanBuffer& buf, const FrameWindow& win, int rowBegin, int rowEnd,
                           ExactStats* stats) const {
  const Impl& im = *impl_;
  const bool tent = im.settings.filter == PixelFilter::kTent;
  const int stride = tent ? 36 : 4;  // (r, g, b, mass) per neighbour: 9 for the tent, 1 for the box
  const int b0 = buf.rowBegin, b1 = buf.rowBegin + buf.rows;
  const int r0 = std::clamp(rowBegin, b0, b1), r1 = rowEnd < 0 ? b1 : std::clamp(rowEnd, r0, b1);
  // Fragments to shade: the output rows, and their neighbours for the tent.
  const int s0 = tent ? std::max(b0, r0 - 1) : r0, s1 = tent ? std::min(b1, r1 + 1) : r1;
  const int W = buf.width;
  const int64_t f0 = buf.pixelStart[buf.PixelIndex(0, s0)];
  const int64_t f1 = s1 > s0 ? buf.pixelStart[buf.PixelIndex(0, s1 - 1) + static_cast<size_t>(W)] : f0;
  std::vector<double> acc(static_cast<size_t>(f1 - f0) * stride, 0.0);
  const auto t0 = Clock::now();
  tbb::enumerable_thread_specific<Scratch> scratch([&] { return Scratch(im.shader->geometry().size()); });
  tbb::parallel_for(tbb::blocked_range<int>(s0, s1, 1), [&](const tbb::blocked_range<int>& rows) {
    Scratch& sc = scratch.local();
    for (int y = rows.begin(); y != rows.end(); ++y)
      for (int x = 0; x < W; ++x) {
        const size_t p = buf.PixelIndex(x, y);
        const int64_t first = buf.pixelStart[p];
        im.ShadePixel(buf, win, buf.fragments.data() + first, buf.pixelStart[p + 1] - first, x, y, W, tent,
                      acc.data() + static_cast<size_t>(first - f0) * stride, static_cast<size_t>(stride), sc);
      }
  });
  Image img;
  img.width = W;
  img.height = r1 - r0;
  img.rgb.assign(static_cast<size_t>(img.width) * img.height * 3, 0.0f);
  const Rgb bg = im.settings.background;
  const int winW = W, winH = win.height > 0 ? win.height : b1;
  auto tentMass = [](int i, int n) {  // ∫ of the tent about pixel i's centre over [0, n]
    double m = 1;
    if (i == 0) m -= 0.125;
    if (i == n - 1) m -= 0.125;
    return m;
  };
  tbb::parallel_for(tbb::blocked_range<int>(r0, r1), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y != rows.end(); ++y)
      for (int x = 0; x < W; ++x) {
        double v[3] = {0, 0, 0}, mass = 0;
        for (int dy = tent ? -1 : 0; dy <= (tent ? 1 : 0); ++dy) {
          const int sy = y + dy;
          if (sy < s0 || sy >= s1) continue;
          for (int dx = tent ? -1 : 0; dx <= (tent ? 1 : 0); ++dx) {
            const int sx = x + dx;
            if (sx < 0 || sx >= W) continue;
            const int k = (-dy + 1) * 3 + (-dx + 1);  // this pixel as seen from the fragment's
            const size_t p = buf.PixelIndex(sx, sy);
            for (int64_t fi = buf.pixelStart[p]; fi < buf.pixelStart[p + 1]; ++fi) {
              const double* a = acc.data() + static_cast<size_t>(fi - f0) * stride + (tent ? 4 * k : 0);
              v[0] += a[0];
              v[1] += a[1];
              v[2] += a[2];
              mass += a[3];
            }
          }
        }
        const double total = tent ? tentMass(x, winW) * tentMass(y, winH) : 1.0;
        ResolvePixel(v, mass, total, bg, img.rgb.data() + 3 * (static_cast<size_t>(y - r0) * W + x));
      }
  });
  if (stats) {
    AddShadeCounts(*stats, scratch);
    stats->shadeSeconds += Since(t0);
  }
  return img;
}

gbuf::Expected<Image> ExactRenderer::Render(const FrameWindow& window, const Progress& progress, ExactStats* stats) const {
  const Impl& im = *impl_;
  FrameWindow win = window;
  if (!(win.scale > 0) || !std::isfinite(win.scale) || !std::isfinite(win.origin.x) || !std::isfinite(win.origin.y))
    return gbuf::Status{gbuf::ErrorCode::kInvalidArgument, "the frame window needs a finite scale > 0 and a finite origin"};
  if (win.width <= 0) win.width = static_cast<int>(std::lround((im.cam.width - win.origin.x) * win.scale));
  if (win.height <= 0) win.height = static_cast<int>(std::lround((im.cam.height - win.origin.y) * win.scale));
  if (win.width < 1 || win.height < 1 || win.width > 65536 || win.height > 65536)
    return gbuf::Status{gbuf::ErrorCode::kInvalidArgument, "the frame window must be 1..65536 pixels each way, got " +
                                                               std::to_string(win.width) + " x " + std::to_string(win.height)};
  const bool tent = im.settings.filter == PixelFilter::kTent;
  const bool identity = win.scale == 1 && win.origin.x == 0 && win.origin.y == 0 && win.width == im.cam.width &&
                        win.height == im.cam.height;
  Image img;
  img.width = win.width;
  img.height = win.height;
  img.rgb.assign(static_cast<size_t>(win.width) * win.height * 3, 0.0f);
  ExactStats local;
  ExactStats& st = stats ? *stats : local;
  if (identity && !im.needPieces) {
    // The box filter and nothing read from the pieces: each pixel is shaded as soon as the scan
    // has its fragments (Σ colour · area plus the background over the rest), so no buffer of
    // them is kept. Scanning and shading are one phase here (counted as scanSeconds).
    const int H = im.cam.height, W = im.cam.width;
    const Rgb bg = im.settings.background;
    tbb::enumerable_thread_specific<Scratch> scratch([&] { return Scratch(im.shader->geometry().size()); });
    const CrossScanBuffer none;  // this path's ShadeFragment reads no pieces
    XsOptions xo;
    xo.pieces = false;
    xo.onPixel = [&](int x, int y, const XsFragment* fr, int n) {
      double acc[4] = {0, 0, 0, 0};
      im.ShadePixel(none, win, fr, n, x, y, W, false, acc, 0, scratch.local());
      ResolvePixel(acc, acc[3], 1.0, bg, img.rgb.data() + 3 * (static_cast<size_t>(y) * W + static_cast<size_t>(x)));
    };
    for (size_t i = 0; i < img.rgb.size(); i += 3)
      for (int c = 0; c < 3; ++c) img.rgb[i + static_cast<size_t>(c)] = static_cast<float>(bg[c]);
    const int band = std::max(1, std::min(H, static_cast<int>(1'000'000 / std::max(1, W))));
    for (int r0 = 0; r0 < H; r0 += band) {
      const int r1 = std::min(H, r0 + band);
      const auto ts = Clock::now();
      xo.rowBegin = r0;
      xo.rowEnd = r1;
      XsStats xs;
      CrossScan(im.eye.xs, xo, &xs);
      st.scanSeconds += Since(ts);
      AddBandScan(st.eye, xs);
      st.eye.fragments += xs.fragments;
      if (progress) progress(static_cast<double>(r1) / H);
    }
    AddShadeCounts(st, scratch);
    return img;
  }
  if (identity) {
    const int H = im.cam.height, W = im.cam.width;
    const int band = std::max(1, std::min(H, static_cast<int>(1'000'000 / std::max(1, W))));
    for (int r0 = 0; r0 < H; r0 += band) {
      const int r1 = std::min(H, r0 + band);
      const auto ts = Clock::now();
      XsStats xs;
      XsOptions xo;
      xo.rowBegin = tent ? std::max(0, r0 - 1) : r0;
      xo.rowEnd = tent ? std::min(H, r1 + 1) : r1;
      xo.pieces = im.needPieces;
      const CrossScanBuffer buf = CrossScan(im.eye.xs, xo, &xs);
      st.scanSeconds += Since(ts);
      AddBandScan(st.eye, xs);
      const Image part = Shade(buf, win, r0, r1, &st);
      st.eye.fragments += buf.pixelStart[buf.PixelIndex(0, r1 - 1) + static_cast<size_t>(W)] - buf.pixelStart[buf.PixelIndex(0, r0)];
      std::copy(part.rgb.begin(), part.rgb.end(), img.rgb.begin() + static_cast<ptrdiff_t>(3 * static_cast<size_t>(r0) * W));
      if (progress) progress(static_cast<double>(r1) / H);
    }
    return img;
  }
  // A re-sampled window: the camera rows under it (and one more each side for the tent),
  // scanned once and cut at the window's grid.
  const double halo = tent ? 1.0 / win.scale : 0.0;
  const int cr0 = static_cast<int>(std::clamp(std::floor(win.origin.y - halo), 0.0, static_cast<double>(im.cam.height)));
  const int cr1 = static_cast<int>(std::clamp(std::ceil(win.origin.y + win.height / win.scale + halo), 0.0,
                                              static_cast<double>(im.cam.height)));
  const auto ts = Clock::now();
  XsStats xs;
  const CrossScanBuffer cam = Scan(cr0, cr1, &xs);
  st.eye = xs;
  const CrossScanBuffer buf = Resample(cam, win.scale, win.origin, win.width, win.height);
  st.scanSeconds += Since(ts);
  if (progress) progress(0.5);
  img = Shade(buf, win, 0, -1, &st);
  if (progress) progress(1.0);
  return img;
}

std::vector<double> ExactRenderer::HiddenAreas(const CrossScanBuffer& buf, const FrameWindow& win) const {
  const Impl& im = *impl_;
  const size_t nl = im.hidden.size();
  std::vector<double> out(buf.fragments.size() * nl, 0.0);
  Scratch sc(im.shader->geometry().size());
  for (int y = buf.rowBegin; y < buf.rowBegin + buf.rows; ++y)
    for (int x = 0; x < buf.width; ++x) {
      const size_t p = buf.PixelIndex(x, y);
      for (int64_t fi = buf.pixelStart[p]; fi < buf.pixelStart[p + 1]; ++fi) {
        const XsFragment& f = buf.fragments[static_cast<size_t>(fi)];
        im.HiddenParts(buf, win, f, x, y, im.eye.source[static_cast<size_t>(f.triangle)], sc);
        for (const Scratch::Cut& c : sc.cuts)
          out[static_cast<size_t>(fi) * nl + c.light] += PolygonArea(sc.cutPoints.data() + c.first, c.count);
      }
    }
  return out;
}

gbuf::Expected<Image> RenderExact(const Scene& scene, const Progress& progress, ExactStats* stats) {
  ExactStats st;
  auto r = ExactRenderer::Create(scene, &st);
  if (!r) return r.status();
  auto img = r.value()->Render({}, progress, &st);
  if (stats) *stats = st;
  return img;
}

}  // namespace render
