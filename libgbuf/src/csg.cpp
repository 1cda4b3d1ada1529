// CSG trees rendered straight into G-buffers: ray intervals per primitive, booleans on interval
// lists (see csg.h for the regularization).
#include "gbuf/csg.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <functional>
#include <limits>

#include <Eigen/Dense>
#include <unsupported/Eigen/Polynomials>
#include <tbb/parallel_for.h>

#include "gbuf/rasterize.h"

namespace gbuf {

// OpenSCAD's Calc::get_fragments_from_r (2021.01). GRID_FINE is OpenSCAD's 2^-20; $fa and $fs
// are clamped to OpenSCAD's minimum 0.01. The count is capped at 1e6 (a guard against a huge r
// with a tiny $fs overflowing the int).
int CircleFragments(double r, double fn, double fa, double fs) {
  constexpr double kGridFine = 0.00000095367431640625;
  constexpr double kMinFaFs = 0.01;
  constexpr double kMaxFragments = 1e6;
  if (!(r >= kGridFine) || std::isinf(fn) || std::isnan(fn)) return 3;
  if (fn > 0.0) return static_cast<int>(std::min(fn >= 3 ? fn : 3.0, kMaxFragments));
  if (!(fa >= kMinFaFs)) fa = kMinFaFs;
  if (!(fs >= kMinFaFs)) fs = kMinFaFs;
  const double f = std::ceil(std::fmax(std::fmin(360.0 / fa, r * 2 * M_PI / fs), 5));
  return static_cast<int>(std::min(f, kMaxFragments));
}


Affine3 Affine3::Inverse() const {
  Affine3 r;
  r.A = A.inverse();
  r.b = -(r.A * b);
  return r;
}

Affine3 Affine3::Translate(double x, double y, double z) {
  Affine3 r;
  r.b = Eigen::Vector3d(x, y, z);
  return r;
}

Affine3 Affine3::Scale(double x, double y, double z) {
  Affine3 r;
  r.A = Eigen::Vector3d(x, y, z).asDiagonal();
  return r;
}

// OpenSCAD's rotate([ax, ay, az]): about X, then Y, then Z (degrees).
Affine3 Affine3::RotateDeg(double ax, double ay, double az) {
  auto rad = [](double d) { return d * M_PI / 180.0; };
  // Exact quarter turns: sin/cos of multiples of 90° are exact, so an axis-aligned part stays
  // axis-aligned to the last bit.
  auto sc = [&](double d, double& s, double& c) {
    const double q = d / 90.0;
    if (q == std::floor(q)) {
      const int k = ((static_cast<int>(std::fmod(q, 4.0)) % 4) + 4) % 4;
      s = k == 1 ? 1 : k == 3 ? -1 : 0;
      c = k == 0 ? 1 : k == 2 ? -1 : 0;
    } else {
      s = std::sin(rad(d));
      c = std::cos(rad(d));
    }
  };
  double sx, cx, sy, cy, sz, cz;
  sc(ax, sx, cx);
  sc(ay, sy, cy);
  sc(az, sz, cz);
  Eigen::Matrix3d Rx, Ry, Rz;
  Rx << 1, 0, 0, 0, cx, -sx, 0, sx, cx;
  Ry << cy, 0, sy, 0, 1, 0, -sy, 0, cy;
  Rz << cz, -sz, 0, sz, cz, 0, 0, 0, 1;
  Affine3 r;
  r.A = Rz * Ry * Rx;
  return r;
}

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();

// One end of an interval: which primitive bounds it there (and which triangle of a polyhedron).
struct Iv {
  double lo, hi;
  int32_t plo, phi;
  int32_t slo, shi;
};
using Ivs = std::vector<Iv>;

// The world line a pixel looks along: o + t·d. The tool-axis render's lines are vertical,
// (x, y, 0) + z·(0, 0, 1) with t = z, and keep their own arithmetic (and the polyhedra's XY bins);
// a view's lines (RenderCsgView in perspective) are general, d pointing toward the viewer.
struct Line {
  Vector3d o = Vector3d::Zero(), d = Vector3d::UnitZ();
  bool vertical = true;
  double x = 0, y = 0;  // vertical lines: where they stand
  static Line Vertical(double x, double y) {
    Line l;
    l.o = Vector3d(x, y, 0);
    l.x = x;
    l.y = y;
    return l;
  }
};

// ---- 2-D shapes: inside tests grown by g (g < 0 shrinks), boundary crossings of a line. ----

// Distance from p to segment ab.
double SegDist(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double L2 = ab.squaredNorm();
  const double s = L2 > 0 ? std::clamp((p - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

// A circle with an explicit $fn of 3 to 8 is the polygon OpenSCAD makes of it (a hex nut trap
// stays hexagonal); other circles are exact.
bool Polygonal(double fn) { return fn >= 3 && fn <= kMaxPolygonalFn; }

// OpenSCAD's n-gon of radius r: vertices at 360°·i/n.
std::vector<Vector2d> NGon(double r, int n) {
  std::vector<Vector2d> p;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    p.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  return p;
}

struct Shape2C {  // compiled Shape2: frames inverted
  Shape2::Kind kind = Shape2::Kind::kPolygon;
  std::vector<std::vector<Vector2d>> loops;
  double r = 0;
  Eigen::Matrix2d Ainv = Eigen::Matrix2d::Identity();
  Vector2d b = Vector2d::Zero();
  double gscale = 1;  // local length per world length (for the growth)
  std::vector<Shape2C> children;
};

Shape2C Compile2(const Shape2& s) {
  Shape2C c;
  c.kind = s.kind;
  c.loops = s.loops;
  c.r = s.r;
  if (s.kind == Shape2::Kind::kCircle && Polygonal(s.fn)) {
    c.kind = Shape2::Kind::kPolygon;
    c.loops = {NGon(s.r, static_cast<int>(s.fn))};
  }
  c.Ainv = s.A.inverse();
  c.b = s.b;
  // Growth in the frame: a local growth of g/σmin grows by at least g in the parent frame (and
  // a local shrink of that much shrinks by at least g), whatever the frame's anisotropy.
  c.gscale = 1.0 / std::max(Eigen::JacobiSVD<Eigen::Matrix2d>(s.A).singularValues().minCoeff(), 1e-300);
  for (const Shape2& k : s.children) c.children.push_back(Compile2(k));
  return c;
}

bool Inside2(const Shape2C& s, const Vector2d& pw, double g) {
  const Vector2d p = s.Ainv * (pw - s.b);
  const double gl = g * s.gscale;
  switch (s.kind) {
    case Shape2::Kind::kCircle: return p.norm() <= s.r + gl;
    case Shape2::Kind::kPolygon: {
      bool in = false;
      double dmin = kInf;
      for (const auto& L : s.loops) {
        const size_t n = L.size();
        for (size_t i = 0, j = n - 1; i < n; j = i++) {
          const Vector2d &a = L[i], &b = L[j];
          if ((a.y() > p.y()) != (b.y() > p.y()) &&
              p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
            in = !in;
          dmin = std::min(dmin, SegDist(p, a, b));
        }
      }
      return gl >= 0 ? (in || dmin <= gl) : (in && dmin >= -gl);
    }
    case Shape2::Kind::kUnion:
      for (const auto& k : s.children)
        if (Inside2(k, p, gl)) return true;
      return false;
    case Shape2::Kind::kIntersection:
      for (const auto& k : s.children)
        if (!Inside2(k, p, gl)) return false;
      return !s.children.empty();
    case Shape2::Kind::kDifference:
      if (s.children.empty() || !Inside2(s.children[0], p, gl)) return false;
      for (size_t i = 1; i < s.children.size(); ++i)
        if (Inside2(s.children[i], p, -gl)) return false;
      return true;
  }
  return false;
}

// Nearest boundary of a 2-D shape to p: its distance and the outward-or-inward unit normal there.
void Nearest2(const Shape2C& s, const Vector2d& pw, double& dbest, Vector2d& nbest) {
  const Vector2d p = s.Ainv * (pw - s.b);
  auto take = [&](double d, const Vector2d& nl) {
    // Back to the parent frame: distances approximately (uniform scale), normals exactly.
    const double dw = d / s.gscale;
    if (dw < dbest) {
      dbest = dw;
      nbest = (s.Ainv.transpose() * nl).normalized();
    }
  };
  switch (s.kind) {
    case Shape2::Kind::kCircle: {
      const double L = p.norm();
      take(std::fabs(L - s.r), L > 0 ? Vector2d(p / L) : Vector2d(1, 0));
      break;
    }
    case Shape2::Kind::kPolygon:
      for (const auto& L : s.loops)
        for (size_t i = 0, j = L.size() - 1; i < L.size(); j = i++) {
          const Vector2d e = L[i] - L[j];
          if (e.squaredNorm() == 0) continue;
          take(SegDist(p, L[j], L[i]), Vector2d(e.y(), -e.x()).normalized());
        }
      break;
    default:
      for (const auto& k : s.children) {
        double d = dbest * s.gscale;
        Vector2d n = nbest;
        Nearest2(k, p, d, n);
        if (d / s.gscale < dbest) take(d, n);
      }
  }
}

// Parameters t where the line o + t·d may cross the boundary of the shape grown by g (a superset
// is fine: the midpoints between them are classified by Inside2). The boundary of a polygon grown
// (or shrunk) by |g| lies on its edges moved by ±g and on the circles of radius |g| around its
// vertices; a circle's on the circle of radius r ± g.
void LineCircle(const Vector2d& o, const Vector2d& d, const Vector2d& c, double r, std::vector<double>& t) {
  const Vector2d w = o - c;
  const double a = d.squaredNorm(), b = 2 * w.dot(d), cc = w.squaredNorm() - r * r;
  if (a == 0 || r < 0) return;
  const double disc = b * b - 4 * a * cc;
  if (disc < 0) return;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  if (q != 0) t.push_back(cc / q);
  t.push_back(q / a);
}

void Crossings2(const Shape2C& s, const Vector2d& ow, const Vector2d& dw, double g, std::vector<double>& t) {
  const Vector2d o = s.Ainv * (ow - s.b), d = s.Ainv * dw;
  const double gl = g * s.gscale;
  switch (s.kind) {
    case Shape2::Kind::kCircle:
      LineCircle(o, d, Vector2d::Zero(), s.r + gl, t);
      if (gl != 0) LineCircle(o, d, Vector2d::Zero(), s.r - gl, t);
      break;
    case Shape2::Kind::kPolygon:
      for (const auto& L : s.loops)
        for (size_t i = 0, j = L.size() - 1; i < L.size(); j = i++) {
          const Vector2d e = L[i] - L[j];
          const double den = d.x() * e.y() - d.y() * e.x();
          const double len = e.norm();
          if (gl != 0) LineCircle(o, d, L[i], std::fabs(gl), t);
          if (den == 0 || len == 0) continue;
          const Vector2d nrm = Vector2d(e.y(), -e.x()) / len;
          for (double sh : {0.0, gl, -gl}) {
            if (sh != 0 && gl == 0) continue;
            const Vector2d w = L[j] + sh * nrm - o;
            const double tt = (w.x() * e.y() - w.y() * e.x()) / den;
            const double u = (w.x() * d.y() - w.y() * d.x()) / den;
            if (u >= -1e-9 && u <= 1 + 1e-9) t.push_back(tt);
          }
        }
      break;
    case Shape2::Kind::kDifference:
      for (size_t k = 0; k < s.children.size(); ++k) Crossings2(s.children[k], o, d, k == 0 ? gl : -gl, t);
      break;
    default:
      for (const auto& k : s.children) Crossings2(k, o, d, gl, t);
  }
}

// Does the segment pw + σ·Ww, |σ| ≤ 1, meet the shape grown by g (dilate) or lie in it (!dilate)?
// A polygon or circle leaf exactly: the segment is sampled at its ends, at its candidate boundary crossings
// and halfway between them, so every piece of it inside (outside) the leaf holds a sample. Booleans
// by (A ∪ B) ⊕ L = A ⊕ L ∪ B ⊕ L, (A ∩ B) ⊕ L ⊆ A ⊕ L ∩ B ⊕ L, (A − B) ⊕ L ⊆ A ⊕ L − B ⊖ L and
// the duals for ⊖ (L the segment): the points passing are a superset of S ⊕ L (dilate) or a
// subset of S ⊖ L, exact for a leaf and for unions (dilate) or intersections (erode), and the
// boundary of that set lies on the leaves' own swept boundaries (what LyingIntervals enumerates).
bool SegmentInside2(const Shape2C& s, const Vector2d& pw, const Vector2d& Ww, bool dilate, double g = 0) {
  if (s.kind == Shape2::Kind::kPolygon || s.kind == Shape2::Kind::kCircle) {
    thread_local std::vector<double> c;  // reused: this runs per sample of a ray (leaves do not recurse)
    c.clear();
    Crossings2(s, pw, Ww, g, c);
    c.erase(std::remove_if(c.begin(), c.end(), [](double v) { return !(v > -1 && v < 1); }), c.end());
    c.push_back(-1);
    c.push_back(1);
    std::sort(c.begin(), c.end());
    c.erase(std::unique(c.begin(), c.end()), c.end());
    for (size_t k = 0; k < c.size(); ++k)
      for (int half = 0; half < 2; ++half) {
        if (half == 1 && k + 1 == c.size()) break;
        const double sg = half == 0 ? c[k] : 0.5 * (c[k] + c[k + 1]);
        const bool in = Inside2(s, pw + sg * Ww, g);
        if (in == dilate) return dilate;
      }
    return !dilate;
  }
  const Vector2d p = s.Ainv * (pw - s.b), W = s.Ainv * Ww;
  const double gl = g * s.gscale;
  switch (s.kind) {
    case Shape2::Kind::kUnion:
      for (const auto& k : s.children)
        if (SegmentInside2(k, p, W, dilate, gl)) return true;
      return false;
    case Shape2::Kind::kIntersection:
      for (const auto& k : s.children)
        if (!SegmentInside2(k, p, W, dilate, gl)) return false;
      return !s.children.empty();
    case Shape2::Kind::kDifference:
      if (s.children.empty() || !SegmentInside2(s.children[0], p, W, dilate, gl)) return false;
      for (size_t i = 1; i < s.children.size(); ++i)
        if (SegmentInside2(s.children[i], p, W, !dilate, -gl)) return false;
      return true;
    default: return false;
  }
}

// The points of the shape's leaves (in the frame A, b above it) where a sweep of the shape along
// the direction normal to `ell` can begin or end across a line: every polygon vertex, and the two
// points of each circle (an ellipse under its frames) where ell·p is extreme, its tangent along
// the sweep.
void CriticalPoints2(const Shape2C& s, const Eigen::Matrix2d& A, const Vector2d& b, const Vector2d& ell,
                     std::vector<Vector2d>& out) {
  const Eigen::Matrix2d A2 = A * s.Ainv.inverse();
  const Vector2d b2 = A * s.b + b;
  if (s.kind == Shape2::Kind::kPolygon) {
    for (const auto& L : s.loops)
      for (const auto& q : L) out.push_back(A2 * q + b2);
  } else if (s.kind == Shape2::Kind::kCircle) {
    const Vector2d m = A2.transpose() * ell;
    const double len = m.norm();
    if (len > 0) {
      const Vector2d e = s.r * (A2 * m) / len;
      out.push_back(b2 + e);
      out.push_back(b2 - e);
    }
  }
  for (const auto& k : s.children) CriticalPoints2(k, A2, b2, ell, out);
}

// Real roots of c[0] + c[1] t + ... + c[4] t^4, polished by Newton steps.
void QuarticRoots(const double c[5], std::vector<double>& out) {
  int deg = 4;
  const double scale = std::max({std::fabs(c[0]), std::fabs(c[1]), std::fabs(c[2]), std::fabs(c[3]), std::fabs(c[4])});
  while (deg > 0 && std::fabs(c[deg]) <= 1e-14 * scale) --deg;
  if (deg <= 0) return;
  Eigen::VectorXd coeff(deg + 1);
  for (int i = 0; i <= deg; ++i) coeff[i] = c[i];
  Eigen::PolynomialSolver<double, Eigen::Dynamic> solver(coeff);
  for (int i = 0; i < solver.roots().size(); ++i) {
    const std::complex<double> z = solver.roots()[i];
    if (std::fabs(z.imag()) > 1e-6 * (1 + std::fabs(z.real()))) continue;
    double x = z.real();
    for (int it = 0; it < 4; ++it) {
      double f = 0, df = 0;
      for (int k = deg; k >= 0; --k) {
        df = df * x + f;
        f = f * x + c[k];
      }
      if (df == 0) break;
      x -= f / df;
    }
    out.push_back(x);
  }
}

// ---- Compiled 3-D tree. ----
struct Prim {
  CsgNode::Kind kind = CsgNode::Kind::kBox;
  Affine3 toLocal;       // world → local
  Eigen::Matrix3d nrm;   // local normal → world normal (inverse transpose of local → world)
  double g = 0;          // growth in local units: + for positive operands, − for subtracted
  // Horizontal growth (CsgTree::hoffset) in local units, for primitives standing upright (local
  // Z along world Z, a similarity in XY); elsewhere it is folded into g (a 3-D growth contains
  // the horizontal one, and a 3-D shrink lies inside the horizontal one).
  double hg = 0;
  bool upright = false;
  double boxGrow[3] = {0, 0, 0};  // horizontal growth of a box that is not upright, per local axis
  bool offsetGrowth = false;      // g holds an offset, not only the regularization
  // A linear_extrude or rotate_extrude lying down (see LyingIntervals): its frame orthonormal, its
  // local Z horizontal in the world, the horizontal growth (CsgTree::hoffset) done by a segment
  // across the ray and a range along local Z instead of folded into g.
  bool lying = false;
  bool lyDilate = true;                  // grown (a positive operand) or shrunk (a subtracted one)
  Vector2d lyN2 = Vector2d::UnitX();     // the ray's local XY direction, unit
  Vector2d lyW2 = Vector2d::UnitY();     // the horizontal direction across it in local XY, unit
  double lyC = 1;                        // |local XY part of the ray direction|
  double lyR = 0;                        // half length of the segment along lyW2, mm
  double lyAx = 0;                       // growth (or shrink) along local Z, mm
  double lyRay = 0;                      // widening (> 0) or narrowing of the intervals along the ray, mm
  std::vector<Vector2d> lyCrit;          // the shape's critical points as (along lyW2 or y, along the ray or x), by the first
  // Shape data.
  Vector3d lo = Vector3d::Zero(), hi = Vector3d::Zero();  // box
  double r = 0, r1 = 0, r2 = 0, z0 = 0, z1 = 0;
  Shape2C shape;
  // Polyhedra: world triangles binned over XY.
  std::vector<std::array<Vector3d, 3>> tris;
  double bx0 = 0, by0 = 0, bh = 1;
  int bnx = 0, bny = 0;
  std::vector<std::vector<int32_t>> bins;
};

struct Node {
  CsgNode::Kind kind;
  Bbox3 bounds;  // world
  int32_t prim = -1;
  std::vector<Node> children;
};

bool IsLeaf(CsgNode::Kind k) {
  return k != CsgNode::Kind::kUnion && k != CsgNode::Kind::kDifference &&
         k != CsgNode::Kind::kIntersection;
}

Bbox3 LocalBounds(const CsgNode& n) {
  Bbox3 b;
  switch (n.kind) {
    case CsgNode::Kind::kBox: {
      const Vector3d lo = n.center ? Vector3d(-0.5 * n.size) : Vector3d::Zero();
      b.Add(lo);
      b.Add(lo + n.size);
      break;
    }
    case CsgNode::Kind::kSphere:
      b.Add(Vector3d(-n.r, -n.r, -n.r));
      b.Add(Vector3d(n.r, n.r, n.r));
      break;
    case CsgNode::Kind::kCylinder: {
      const double R = std::max(n.r1, n.r2), z0 = n.center ? -0.5 * n.h : 0;
      b.Add(Vector3d(-R, -R, z0));
      b.Add(Vector3d(R, R, z0 + n.h));
      break;
    }
    case CsgNode::Kind::kTorus:
      b.Add(Vector3d(-(n.r1 + n.r2), -(n.r1 + n.r2), -n.r2));
      b.Add(Vector3d(n.r1 + n.r2, n.r1 + n.r2, n.r2));
      break;
    default:
      break;
  }
  return b;
}

// Bounds of a 2-D shape in its parent frame.
void Bounds2(const Shape2& s, const Eigen::Matrix2d& A, const Vector2d& b, double& x0, double& y0,
             double& x1, double& y1) {
  const Eigen::Matrix2d A2 = A * s.A;
  const Vector2d b2 = A * s.b + b;
  auto add = [&](const Vector2d& p) {
    const Vector2d q = A2 * p + b2;
    x0 = std::min(x0, q.x());
    y0 = std::min(y0, q.y());
    x1 = std::max(x1, q.x());
    y1 = std::max(y1, q.y());
  };
  if (s.kind == Shape2::Kind::kCircle) {
    for (double u : {-s.r, s.r})
      for (double v : {-s.r, s.r}) add(Vector2d(u, v));
  } else if (s.kind == Shape2::Kind::kPolygon) {
    for (const auto& L : s.loops)
      for (const auto& p : L) add(p);
  } else if (s.kind == Shape2::Kind::kDifference && !s.children.empty()) {
    Bounds2(s.children[0], A2, b2, x0, y0, x1, y1);
  } else {
    for (const auto& k : s.children) Bounds2(k, A2, b2, x0, y0, x1, y1);
  }
}

Bbox3 LeafLocalBounds(const CsgNode& n) {
  if (n.kind == CsgNode::Kind::kLinearExtrude || n.kind == CsgNode::Kind::kRotateExtrude) {
    double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
    Bounds2(n.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), x0, y0, x1, y1);
    Bbox3 b;
    if (!(x0 <= x1)) return b;
    if (n.kind == CsgNode::Kind::kLinearExtrude) {
      const double z0 = n.center ? -0.5 * n.h : 0;
      b.Add(Vector3d(x0, y0, z0));
      b.Add(Vector3d(x1, y1, z0 + n.h));
    } else {
      const double R = std::max(std::fabs(x0), std::fabs(x1));
      b.Add(Vector3d(-R, -R, y0));
      b.Add(Vector3d(R, R, y1));
    }
    return b;
  }
  if (n.kind == CsgNode::Kind::kPolyhedron) return n.mesh.Bounds();
  return LocalBounds(n);
}

Bbox3 Transformed(const Bbox3& b, const Affine3& T) {
  Bbox3 o;
  if (b.empty) return o;
  for (int k = 0; k < 8; ++k)
    o.Add(T(Vector3d(k & 1 ? b.max.x() : b.min.x(), k & 2 ? b.max.y() : b.min.y(),
                     k & 4 ? b.max.z() : b.min.z())));
  return o;
}

Bbox3 Overlap(const Bbox3& a, const Bbox3& b) {
  Bbox3 o;
  if (a.empty || b.empty) return o;
  const Vector3d lo = a.min.cwiseMax(b.min), hi = a.max.cwiseMin(b.max);
  if ((lo.array() > hi.array()).any()) return o;
  o.Add(lo);
  o.Add(hi);
  return o;
}

struct Compiled {
  Node root;
  std::vector<Prim> prims;
  double eps = 0;
  double offset = 0;
  double hoffset = 0;
  double maxAniso = 1;  // largest σmax/σmin of a primitive's transform: eps moves a face ≤ eps·this
  double cullExtra = 0; // how far a lying primitive's growth reaches beyond eps + hoffset, mm
};

// A cylinder of $fn 3..8 as OpenSCAD's polygonal prism (a linear_extrude of the n-gon, which
// can be offset) or frustum (a polyhedron).
CsgNode PolygonalCylinder(const CsgNode& n) {
  if (n.r1 == n.r2) {
    CsgNode e;
    e.kind = CsgNode::Kind::kLinearExtrude;
    e.transform = n.transform;
    e.loc = n.loc;
    e.h = n.h;
    e.center = n.center;
    e.shape.kind = Shape2::Kind::kPolygon;
    e.shape.loops = {NGon(n.r1, static_cast<int>(n.fn))};
    return e;
  }
  CsgNode p;
  p.kind = CsgNode::Kind::kPolyhedron;
  p.transform = n.transform;
  p.loc = n.loc;
  const int k = static_cast<int>(n.fn);
  const double z0 = n.center ? -0.5 * n.h : 0, z1 = z0 + n.h;
  const auto lo = NGon(n.r1, k), hi = NGon(n.r2, k);
  auto& V = p.mesh.vertices;
  auto& F = p.mesh.triangles;
  const int32_t cb = 0, ct = 1;
  V.emplace_back(0, 0, z0);
  V.emplace_back(0, 0, z1);
  for (int i = 0; i < k; ++i) V.emplace_back(lo[i].x(), lo[i].y(), z0);
  for (int i = 0; i < k; ++i) V.emplace_back(hi[i].x(), hi[i].y(), z1);
  for (int i = 0; i < k; ++i) {
    const int32_t a = 2 + i, b = 2 + (i + 1) % k, A = 2 + k + i, B = 2 + k + (i + 1) % k;
    F.push_back({cb, b, a});  // bottom, outward (−Z)
    F.push_back({ct, A, B});  // top
    F.push_back({a, b, B});   // side
    F.push_back({a, B, A});
  }
  return p;
}

// Local Z along world Z, and a similarity (a rotation, or a reflection) in XY; sxy its scale.
bool UprightFrame(const Eigen::Matrix3d& A, double& sxy) {
  sxy = std::sqrt(std::fabs(A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0)));
  const double tol = 1e-12 * (1 + A.cwiseAbs().maxCoeff());
  const bool rot = std::fabs(A(0, 0) - A(1, 1)) <= tol * (1 + sxy) && std::fabs(A(0, 1) + A(1, 0)) <= tol * (1 + sxy);
  const bool refl = std::fabs(A(0, 0) + A(1, 1)) <= tol * (1 + sxy) && std::fabs(A(0, 1) - A(1, 0)) <= tol * (1 + sxy);
  return std::fabs(A(0, 2)) <= tol && std::fabs(A(1, 2)) <= tol && std::fabs(A(2, 0)) <= tol &&
         std::fabs(A(2, 1)) <= tol && (rot || refl) && sxy > 0;
}

// A primitive under x = Q·D·l + b (Q orthogonal, D a positive diagonal: a scale, then a rotation
// or a mirror) as the same solid under Q (and b) alone, D folded into its own sizes: a
// linear_extrude (D's XY part becomes a frame of its shape), a cylinder of equal radii (the extrude
// of its circle, an ellipse under D), a rotate_extrude or torus scaled evenly about its axis (D's
// radial and axial parts on its profile), a sphere scaled evenly (its rotation dropped: a sphere
// does not change under it). False for other transforms and primitives.
bool FoldScale(const CsgNode& n, const Affine3& T, CsgNode& out, Affine3& Tq) {
  const Eigen::Matrix3d& A = T.A;
  const Vector3d s(A.col(0).norm(), A.col(1).norm(), A.col(2).norm());
  if (!(s.minCoeff() > 0)) return false;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (std::fabs(A.col(i).dot(A.col(j))) > 1e-12 * s[i] * s[j]) return false;
  auto same = [](double a, double b) { return std::fabs(a - b) <= 1e-12 * std::max(a, b); };
  Tq.A = A * s.cwiseInverse().asDiagonal();
  Tq.b = T.b;
  out = CsgNode{};
  out.loc = n.loc;
  auto wrap = [](const Shape2& inner, double sx, double sy) {
    Shape2 w;
    w.kind = Shape2::Kind::kUnion;
    w.A = Vector2d(sx, sy).asDiagonal();
    w.children = {inner};
    return w;
  };
  switch (n.kind) {
    case CsgNode::Kind::kLinearExtrude:
    case CsgNode::Kind::kCylinder: {
      if (n.kind == CsgNode::Kind::kCylinder && n.r1 != n.r2) return false;
      Shape2 inner = n.shape;
      if (n.kind == CsgNode::Kind::kCylinder) {
        inner = Shape2{};
        inner.kind = Shape2::Kind::kCircle;
        inner.r = n.r1;  // fn 0: exact (a $fn of 3..8 became a polygon before)
      }
      out.kind = CsgNode::Kind::kLinearExtrude;
      out.h = n.h * s.z();
      out.center = n.center;
      out.shape = wrap(inner, s.x(), s.y());
      return true;
    }
    case CsgNode::Kind::kRotateExtrude:
      if (!same(s.x(), s.y())) return false;
      out.kind = CsgNode::Kind::kRotateExtrude;
      out.shape = wrap(n.shape, s.x(), s.z());
      return true;
    case CsgNode::Kind::kTorus:
      if (!same(s.x(), s.y())) return false;
      out.kind = CsgNode::Kind::kRotateExtrude;
      out.shape.kind = Shape2::Kind::kCircle;
      out.shape.r = n.r2;
      out.shape.A = Vector2d(s.x(), s.z()).asDiagonal();
      out.shape.b = Vector2d(s.x() * n.r1, 0);
      return true;
    case CsgNode::Kind::kSphere:
      if (!same(s.x(), s.y()) || !same(s.x(), s.z())) return false;
      out.kind = CsgNode::Kind::kSphere;
      out.r = n.r * s.x();
      Tq.A = Eigen::Matrix3d::Identity();
      return true;
    default: return false;
  }
}

Node CompileNode(const CsgNode& n, const Affine3& parent, int sign, double eps, Compiled& c,
                 bool folded = false, bool lying = false) {
  if (n.kind == CsgNode::Kind::kCylinder && Polygonal(n.fn))
    return CompileNode(PolygonalCylinder(n), parent, sign, eps, c);
  const Affine3 T = parent * n.transform;
  Node out;
  out.kind = n.kind;
  if (IsLeaf(n.kind) && !folded && c.hoffset != 0 && c.offset == 0) {
    // The conservative plane: a primitive that is not upright but is scaled and then turned is the
    // same solid, D folded in, under an orthonormal frame. Where that frame stands upright the
    // horizontal growth is the upright one (exact on horizontal faces, where the 3-D growth would
    // raise them); where its local Z lies horizontal, LyingIntervals grows it (a linear_extrude or
    // cylinder turned on its side, a rotate_extrude or torus with a horizontal axis). Tilted ones
    // keep the 3-D growth: they have no horizontal planar face.
    double sxy = 0;
    CsgNode f;
    Affine3 Tq;
    if (!UprightFrame(T.A, sxy) && FoldScale(n, T, f, Tq)) {
      const bool up = UprightFrame(Tq.A, sxy);
      const bool flat = f.kind != CsgNode::Kind::kSphere && std::fabs(Tq.A(2, 2)) <= 1e-12;
      if (up || flat) {
        f.transform = Tq;
        out = CompileNode(f, Affine3{}, sign, eps, c, true, !up);
        out.bounds = Transformed(LeafLocalBounds(n), T);
        return out;
      }
    }
  }
  if (IsLeaf(n.kind)) {
    Prim p;
    p.kind = n.kind;
    p.toLocal = T.Inverse();
    p.nrm = p.toLocal.A.transpose();
    // World lengths to local ones by the smallest singular value: a local growth of w/σmin
    // grows the solid by at least w in every direction (and a shrink shrinks it by at least w).
    const double smin = std::max(Eigen::JacobiSVD<Eigen::Matrix3d>(T.A).singularValues().minCoeff(), 1e-300);
    // Every operand, positive or subtracted, is grown: coincident faces then overlap instead of
    // leaving a skin, a crack or (for adjacent cutters) a wall eps thin.
    p.g = (eps + sign * c.offset) / smin;
    {
      const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(T.A).singularValues();
      c.maxAniso = std::max(c.maxAniso, sv.maxCoeff() / smin);
    }
    // Candidates for the grown boundary only where the growth is more than the regularization.
    p.offsetGrowth = c.offset != 0 || c.hoffset != 0;
    const double hw = sign * c.hoffset;
    {
      double sxy = 0;
      p.upright = UprightFrame(T.A, sxy) && n.kind != CsgNode::Kind::kPolyhedron;
      if (hw != 0 && !lying) {
        if (p.upright) {
          p.hg = hw / sxy;
        } else if (n.kind == CsgNode::Kind::kBox) {
          // Any frame: the world disc of radius |hw| seen in the box's frame is an ellipse whose
          // extent along local axis k is |hw|·|(A⁻¹(k,0), A⁻¹(k,1))|. Growing (shrinking) each axis
          // by it contains (lies in) the box grown (shrunk) by the disc, and leaves every face whose
          // normal is world vertical in place (a part placed Y-up, a box turned about Z).
          const Eigen::Matrix3d& Ai = p.toLocal.A;
          for (int k = 0; k < 3; ++k) p.boxGrow[k] = hw * std::hypot(Ai(k, 0), Ai(k, 1));
        } else {
          p.g += hw / smin;
        }
      }
    }
    switch (n.kind) {
      case CsgNode::Kind::kBox:
        p.lo = n.center ? Vector3d(-0.5 * n.size) : Vector3d::Zero();
        p.hi = p.lo + n.size;
        break;
      case CsgNode::Kind::kSphere: p.r = n.r; break;
      case CsgNode::Kind::kCylinder:
        p.r1 = n.r1;
        p.r2 = n.r2;
        p.z0 = n.center ? -0.5 * n.h : 0;
        p.z1 = p.z0 + n.h;
        break;
      case CsgNode::Kind::kTorus:
        p.r1 = n.r1;
        p.r2 = n.r2;
        break;
      case CsgNode::Kind::kLinearExtrude:
        p.z0 = n.center ? -0.5 * n.h : 0;
        p.z1 = p.z0 + n.h;
        p.shape = Compile2(n.shape);
        break;
      case CsgNode::Kind::kRotateExtrude: p.shape = Compile2(n.shape); break;
      case CsgNode::Kind::kPolyhedron: {
        Bbox3 wb;
        for (const auto& t : n.mesh.triangles) {
          std::array<Vector3d, 3> w;
          for (int k = 0; k < 3; ++k) w[k] = T(n.mesh.vertices[static_cast<size_t>(t[k])]);
          // A mirroring transform turns the winding inside out: keep it outward.
          if (T.A.determinant() < 0) std::swap(w[1], w[2]);
          for (const auto& v : w) wb.Add(v);
          p.tris.push_back(w);
        }
        if (!wb.empty) {
          const double area = std::max(wb.size().x() * wb.size().y(), 1e-12);
          p.bh = std::max(std::sqrt(area / std::max<double>(1, p.tris.size())), 1e-6);
          p.bx0 = wb.min.x();
          p.by0 = wb.min.y();
          // Cell indices are clamped in double before the cast: a coordinate of 1e32 would
          // overflow int (undefined behaviour; found by the CSG fuzzer).
          auto cellOf = [&](double v, int n) { return static_cast<int>(std::clamp(v / p.bh, 0.0, n - 1.0)); };
          p.bnx = cellOf(wb.size().x(), 4096) + 1;
          p.bny = cellOf(wb.size().y(), 4096) + 1;
          p.bins.assign(static_cast<size_t>(p.bnx) * p.bny, {});
          for (int32_t t = 0; t < static_cast<int32_t>(p.tris.size()); ++t) {
            const auto& w = p.tris[static_cast<size_t>(t)];
            const double x0 = std::min({w[0].x(), w[1].x(), w[2].x()}), x1 = std::max({w[0].x(), w[1].x(), w[2].x()});
            const double y0 = std::min({w[0].y(), w[1].y(), w[2].y()}), y1 = std::max({w[0].y(), w[1].y(), w[2].y()});
            const int i0 = cellOf(x0 - p.bx0, p.bnx), i1 = cellOf(x1 - p.bx0, p.bnx);
            const int j0 = cellOf(y0 - p.by0, p.bny), j1 = cellOf(y1 - p.by0, p.bny);
            for (int j = j0; j <= j1; ++j)
              for (int i = i0; i <= i1; ++i) p.bins[static_cast<size_t>(j) * p.bnx + i].push_back(t);
          }
        }
        break;
      }
      default: break;
    }
    if (lying) {
      // The world disc of radius r = |hw| lies, in this orthonormal frame, in the plane normal to the
      // ray direction d (world Z seen here; d_z ≈ 0). With c = |d_xy|, ŵ = ẑ × d / c (horizontal in
      // the world) and v = d × ŵ: the disc lies in seg_ŵ(r) ⊕ seg_v(r) ⊆ seg_ŵ(r) ⊕ seg_ẑ(r + δ) ⊕
      // seg_d(δ), δ = r·|d_z| / c (≈ 0). The regularization's eps ball is taken as 2·eps on each.
      const Vector3d d = p.toLocal.A.col(2);
      const double cxy = std::hypot(d.x(), d.y());
      const double r = std::fabs(hw), delta = r * std::fabs(d.z()) / cxy, e2 = 2 * eps;
      p.lying = true;
      p.lyDilate = hw > 0;
      p.lyC = cxy;
      p.lyN2 = Vector2d(d.x(), d.y()) / cxy;
      p.lyW2 = Vector2d(-p.lyN2.y(), p.lyN2.x());
      p.lyR = r + (p.lyDilate ? e2 : 0);
      p.lyRay = p.lyDilate ? delta + e2 : -delta;
      // A revolution is swept at the ray's local z where it meets world z = 0; along the ray local
      // z drifts by d_z·z, bounded by the primitive's world heights.
      const Bbox3 wb = Transformed(LeafLocalBounds(n), T);
      const double drift = n.kind == CsgNode::Kind::kRotateExtrude
                               ? std::fabs(d.z()) * (std::max(std::fabs(wb.min.z()), std::fabs(wb.max.z())) + r + 1)
                               : 0;
      p.lyAx = r + delta + drift + (p.lyDilate ? e2 : 0);
      const bool ext = n.kind == CsgNode::Kind::kLinearExtrude;
      const Vector2d ell = ext ? p.lyN2 : Vector2d(1, 0), along = ext ? p.lyW2 : Vector2d(0, 1);
      std::vector<Vector2d> pts;
      CriticalPoints2(p.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), ell, pts);
      for (const Vector2d& q : pts) p.lyCrit.emplace_back(q.dot(along), q.dot(ell));
      std::sort(p.lyCrit.begin(), p.lyCrit.end(), [](const Vector2d& a, const Vector2d& b) { return a.x() < b.x(); });
      c.cullExtra = std::max(c.cullExtra, delta + drift + e2);
    }
    out.prim = static_cast<int32_t>(c.prims.size());
    c.prims.push_back(std::move(p));
    out.bounds = n.kind == CsgNode::Kind::kPolyhedron ? Transformed(n.mesh.Bounds(), T)
                                                      : Transformed(LeafLocalBounds(n), T);
    return out;
  }
  for (size_t i = 0; i < n.children.size(); ++i) {
    const int s = n.kind == CsgNode::Kind::kDifference && i > 0 ? -sign : sign;
    out.children.push_back(CompileNode(n.children[i], T, s, eps, c));
  }
  if (n.kind == CsgNode::Kind::kUnion) {
    for (const Node& k : out.children)
      if (!k.bounds.empty) {
        out.bounds.Add(k.bounds.min);
        out.bounds.Add(k.bounds.max);
      }
  } else if (n.kind == CsgNode::Kind::kDifference) {
    if (!out.children.empty()) out.bounds = out.children[0].bounds;
  } else if (!out.children.empty()) {
    out.bounds = out.children[0].bounds;
    for (size_t i = 1; i < out.children.size(); ++i) out.bounds = Overlap(out.bounds, out.children[i].bounds);
  }
  return out;
}

double AutoEps(const CsgTree& tree, const Bbox3& b) {
  if (tree.eps > 0) return tree.eps;
  const double m = b.empty ? 1 : std::max(b.min.cwiseAbs().maxCoeff(), b.max.cwiseAbs().maxCoeff());
  return 1e-9 * (1 + m);
}

Compiled Compile(const CsgTree& tree) {
  Compiled c;
  const Bbox3 b = CsgBounds(tree);
  c.eps = AutoEps(tree, b);
  c.offset = tree.offset;
  c.hoffset = tree.hoffset;
  c.root = CompileNode(tree.root, Affine3{}, +1, c.eps, c);
  return c;
}

// Intervals of world z where the local line o + z·d is inside the primitive, from candidate
// crossings and inside tests at the midpoints between them (plus the outer ends).
template <class InsideF>
void FromCrossings(std::vector<double>& t, InsideF inside, int32_t id, Ivs& out) {
  std::sort(t.begin(), t.end());
  t.erase(std::unique(t.begin(), t.end()), t.end());
  for (size_t k = 0; k + 1 < t.size(); ++k) {
    if (!inside(0.5 * (t[k] + t[k + 1]))) continue;
    if (!out.empty() && out.back().hi == t[k]) out.back().hi = t[k + 1];
    else out.push_back({t[k], t[k + 1], id, id, -1, -1});
  }
}

void Quadratic(double a, double b, double c, std::vector<double>& t) {
  if (a == 0) {
    if (b != 0) t.push_back(-c / b);
    return;
  }
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  t.push_back(q / a);
  if (q != 0) t.push_back(c / q);
}

// The z of every vertex of the shape's polygons and the top and bottom of its circles, in the
// (ρ, z) plane: where the horizontal extent of a profile can change.
void ProfileZs(const Shape2C& s, const Eigen::Matrix2d& A, const Vector2d& b, std::vector<double>& zs) {
  const Eigen::Matrix2d A2 = A * s.Ainv.inverse();
  const Vector2d b2 = A * s.b + b;
  if (s.kind == Shape2::Kind::kPolygon) {
    for (const auto& L : s.loops)
      for (const auto& q : L) zs.push_back((A2 * q + b2).y());
  } else if (s.kind == Shape2::Kind::kCircle) {
    const double r = s.r * A2.row(1).norm();  // the z extent of the (elliptic) circle
    zs.push_back(b2.y() - r);
    zs.push_back(b2.y() + r);
    zs.push_back(b2.y());
  }
  for (const auto& k : s.children) ProfileZs(k, A2, b2, zs);
}

// Upright primitives grown (hg > 0) or shrunk (hg < 0) horizontally by |hg|: the set of points
// whose horizontal disk of radius |hg| meets (lies in) the primitive. The local line is
// vertical: o + z·d with d = (0, 0, d_z).
void UprightIntervals(const Prim& p, int32_t id, const Vector3d& o, const Vector3d& d, Ivs& out,
                      std::vector<double>& t) {
  const double g = p.g, hg = p.hg, ah = std::fabs(hg);
  const double rho = std::hypot(o.x(), o.y());
  // A local z range [a, b] as world z (d_z may be negative under a mirror).
  auto push = [&](double a, double b) {
    if (!(a < b)) return;
    double t0 = (a - o.z()) / d.z(), t1 = (b - o.z()) / d.z();
    if (t0 > t1) std::swap(t0, t1);
    out.push_back({t0, t1, id, id, -1, -1});
  };
  switch (p.kind) {
    case CsgNode::Kind::kBox:
      for (int k = 0; k < 2; ++k)
        if (o[k] < p.lo[k] - g - hg || o[k] > p.hi[k] + g + hg) return;
      push(p.lo.z() - g, p.hi.z() + g);
      return;
    case CsgNode::Kind::kSphere: {
      const double R = p.r + g, dr = hg > 0 ? std::max(0.0, rho - ah) : rho + ah;
      if (dr > R) return;
      const double w = std::sqrt(R * R - dr * dr);
      push(-w, w);
      return;
    }
    case CsgNode::Kind::kTorus: {
      const double r = p.r2 + g, dr = hg > 0 ? std::max(0.0, std::fabs(rho - p.r1) - ah) : std::fabs(rho - p.r1) + ah;
      if (dr > r) return;
      const double w = std::sqrt(r * r - dr * dr);
      push(-w, w);
      return;
    }
    case CsgNode::Kind::kCylinder: {
      // The cross-section at height z is the disk r(z) (+ the 3-D growth), grown or shrunk by hg.
      const double k = (p.r2 - p.r1) / (p.z1 - p.z0);
      const double r0 = p.r1 + g * std::sqrt(1 + k * k) - k * p.z0 + hg;
      const double z0 = p.z0 - g, z1 = p.z1 + g;
      const double base = p.r1 + g * std::sqrt(1 + k * k) - k * p.z0;
      // ρ ≤ r0 + k z, and r(z) ≥ 0 itself (no cross-section beyond the apex).
      double a = z0, b = z1;
      if (k == 0) {
        if (rho > r0 || base < 0) return;
      } else {
        const double zr = (rho - r0) / k, za = -base / k;
        if (k > 0) a = std::max({a, zr, za});
        else b = std::min({b, zr, za});
      }
      push(a, b);
      return;
    }
    case CsgNode::Kind::kLinearExtrude:
      if (Inside2(p.shape, Vector2d(o.x(), o.y()), g + hg)) push(p.z0 - g, p.z1 + g);
      return;
    case CsgNode::Kind::kRotateExtrude: {
      // The profile's horizontal segment [ρ − |hg|, ρ + |hg|] (clamped at the axis) at height z
      // must meet (lie in) the profile.
      const double a = std::max(0.0, rho - ah), b = rho + ah;
      for (double r : {a, rho, b}) Crossings2(p.shape, Vector2d(r, 0), Vector2d(0, 1), g, t);
      ProfileZs(p.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), t);
      // (Sampled by SegmentInside2: a candidate crossing of the g-grown boundary is not always a
      // crossing, and counting one as such dropped a cutter's floor near its axis.)
      auto inside = [&](double z) {
        return SegmentInside2(p.shape, Vector2d(0.5 * (a + b), z), Vector2d(0.5 * (b - a), 0), hg > 0, g);
      };
      std::sort(t.begin(), t.end());
      t.erase(std::unique(t.begin(), t.end()), t.end());
      for (size_t k = 0; k + 1 < t.size(); ++k)
        if (inside(0.5 * (t[k] + t[k + 1]))) {
          push(t[k], t[k + 1]);
        }
      // Merge touching pieces (push converts to world z; order is reversed under a mirror).
      std::sort(out.begin(), out.end(), [](const Iv& u, const Iv& v) { return u.lo < v.lo; });
      size_t w = 0;
      for (size_t k = 0; k < out.size(); ++k) {
        if (w > 0 && out[k].lo <= out[w - 1].hi) {
          out[w - 1].hi = std::max(out[w - 1].hi, out[k].hi);
          continue;
        }
        out[w++] = out[k];
      }
      out.resize(w);
      return;
    }
    default: return;
  }
}

// A primitive lying down (Prim::lying), grown (shrunk) by K = seg_ŵ(lyR) ⊕ seg_ẑ(lyAx) ⊕
// seg_d(lyRay) ⊇ the world's horizontal disc (see CompileNode), along the vertical world line
// through (x, y): in the local frame o + z·d, d ≈ (d_xy, 0).
//  - linear_extrude, shape S × [z0, z1]: (S ⊕ seg_ŵ) × [z0 − lyAx, z1 + lyAx] (⊖ and shrunk for a
//    subtracted one), then widened along the ray. Along the ray S ⊕ seg_ŵ changes only where the
//    line shifted by ±ŵ·lyR crosses S's boundary or where the line meets the sweep of a critical
//    point of S (a vertex, a circle's point with its tangent along ŵ); between those candidates one
//    SegmentInside2 test classifies each piece. An edge of S along ŵ (a face turned horizontal)
//    stays where it is: exact there.
//  - rotate_extrude, profile S in (ρ, y), axis local Z: a point q is in P ⊕ (seg_ŵ ⊕ seg_ẑ) iff the
//    rectangle [ρmin, ρmax] × [q_z ± lyAx] of the profile plane meets S, where ρ runs over the
//    radii of the segment q ± ŵ·lyR: with τ = q_xy·d̂ and l = |q_xy·ŵ| (constant along the ray),
//    ρmin = √(τ² + max(0, l − lyR)²), ρmax = √(τ² + (l + lyR)²). So per ray: the set I of radii
//    whose axial segment at the ray's local z meets (lies in) S — candidates where the band's edges
//    cross S and S's critical points in the band, classified as above — then each run [u, v] of I
//    gives |τ| ∈ [√(u² − lmax²)⁺, √(v² − lmin²)] (grown) or [√(u² − lmin²)⁺, √(v² − lmax²)]
//    (shrunk), in closed form. At the top of a band ρ = R (a horizontal generator, the top of a
//    torus or of a lying cylinder) over a cell centred on it, τ = R: exact.
void LyingIntervals(const Prim& p, int32_t id, double x, double y, Ivs& out, std::vector<double>& t) {
  const Vector3d o = p.toLocal(Vector3d(x, y, 0));
  const Vector3d d = p.toLocal.A.col(2);
  const Vector2d o2(o.x(), o.y());
  const bool dil = p.lyDilate;
  // The critical points whose first coordinate lies within `half` of `sc`.
  auto crit = [&](double sc, double half, auto&& take) {
    const double lo = sc - half * (1 + 1e-12) - 1e-300, hi = sc + half * (1 + 1e-12) + 1e-300;
    auto it = std::lower_bound(p.lyCrit.begin(), p.lyCrit.end(), lo,
                               [](const Vector2d& a, double v) { return a.x() < v; });
    for (; it != p.lyCrit.end() && it->x() <= hi; ++it) take(it->y());
  };
  thread_local Ivs raw;  // reused: this runs per pixel
  raw.clear();
  if (p.kind == CsgNode::Kind::kLinearExtrude) {
    const Vector2d d2(d.x(), d.y()), W = p.lyR * p.lyW2;
    const double zlo = dil ? p.z0 - p.lyAx : p.z0 + p.lyAx, zhi = dil ? p.z1 + p.lyAx : p.z1 - p.lyAx;
    if (!(zlo < zhi)) return;
    if (d.z() != 0) {
      t.push_back((zlo - o.z()) / d.z());
      t.push_back((zhi - o.z()) / d.z());
    }
    Crossings2(p.shape, o2 + W, d2, 0, t);
    Crossings2(p.shape, o2 - W, d2, 0, t);
    const double u0 = o2.dot(p.lyN2);
    crit(o2.dot(p.lyW2), p.lyR, [&](double u) { t.push_back((u - u0) / p.lyC); });
    if (t.empty()) return;
    FromCrossings(t, [&](double z) {
      const Vector3d q = o + z * d;
      return q.z() >= zlo && q.z() <= zhi && SegmentInside2(p.shape, Vector2d(q.x(), q.y()), W, dil);
    }, id, raw);
  } else {
    const double a0 = o.z(), R = p.lyAx;
    thread_local std::vector<double> rc;  // candidate radii
    rc.clear();
    rc.push_back(0);
    Crossings2(p.shape, Vector2d(0, a0 - R), Vector2d(1, 0), 0, rc);
    Crossings2(p.shape, Vector2d(0, a0 + R), Vector2d(1, 0), 0, rc);
    crit(a0, R, [&](double u) { rc.push_back(u); });
    rc.erase(std::remove_if(rc.begin(), rc.end(), [](double v) { return !(v >= 0); }), rc.end());
    std::sort(rc.begin(), rc.end());
    rc.erase(std::unique(rc.begin(), rc.end()), rc.end());
    const double tau0 = o2.dot(p.lyN2), l = std::fabs(o2.dot(p.lyW2));
    const double lmin = std::max(0.0, l - p.lyR), lmax = l + p.lyR;
    auto emit = [&](double u, double v) {
      const double hi2 = dil ? v * v - lmin * lmin : v * v - lmax * lmax;
      const double lo2 = dil ? u * u - lmax * lmax : u * u - lmin * lmin;
      if (!(hi2 >= 0)) return;
      const double th = std::sqrt(hi2), tl = lo2 > 0 ? std::sqrt(lo2) : 0;
      if (tl > th) return;
      auto push = [&](double a, double b) { raw.push_back({(a - tau0) / p.lyC, (b - tau0) / p.lyC, id, id, -1, -1}); };
      if (tl == 0) {
        push(-th, th);
      } else {
        push(-th, -tl);
        push(tl, th);
      }
    };
    bool inRun = false;
    double runLo = 0;
    for (size_t k = 0; k + 1 < rc.size(); ++k) {
      const bool in = SegmentInside2(p.shape, Vector2d(0.5 * (rc[k] + rc[k + 1]), a0), Vector2d(0, R), dil);
      if (in && !inRun) runLo = rc[k];
      if (!in && inRun) emit(runLo, rc[k]);
      inRun = in;
    }
    if (inRun) emit(runLo, rc.back());
    std::sort(raw.begin(), raw.end(), [](const Iv& a, const Iv& b) { return a.lo < b.lo; });
  }
  for (const Iv& v0 : raw) {
    Iv v = v0;
    v.lo -= p.lyRay;
    v.hi += p.lyRay;
    if (!(v.lo < v.hi)) continue;
    if (!out.empty() && v.lo <= out.back().hi) {
      out.back().hi = std::max(out.back().hi, v.hi);
      continue;
    }
    out.push_back(v);
  }
}

// Intervals of a general line through a polyhedron: each triangle projected on the plane
// across the line (every vertex by the same arithmetic, so the watertight coverage rule of the
// rasterizer holds on the projection), crossings sorted by the winding of the solid.
void PolyhedronAlongLine(const Prim& p, int32_t id, const Line& L, Ivs& out);

void PrimIntervals(const Prim& p, int32_t id, const Line& L, Ivs& out,
                   std::vector<double>& t) {
  out.clear();
  t.clear();
  const double x = L.x, y = L.y;
  // The world line in local coordinates: o + t·d (t = z for the vertical lines).
  const Vector3d o = L.vertical ? p.toLocal(Vector3d(x, y, 0)) : p.toLocal(L.o);
  const Vector3d d = L.vertical ? Vector3d(p.toLocal.A.col(2)) : Vector3d(p.toLocal.A * L.d);
  const double g = p.g;
  if (!L.vertical && p.kind == CsgNode::Kind::kPolyhedron) {
    PolyhedronAlongLine(p, id, L, out);
    return;
  }
  if (p.upright && p.hg != 0 && L.vertical) {
    UprightIntervals(p, id, o, d, out, t);
    return;
  }
  if (p.lying && L.vertical) {
    LyingIntervals(p, id, x, y, out, t);
    return;
  }
  switch (p.kind) {
    case CsgNode::Kind::kBox: {
      double t0 = -kInf, t1 = kInf;
      for (int k = 0; k < 3; ++k) {
        const double lo = p.lo[k] - g - p.boxGrow[k], hi = p.hi[k] + g + p.boxGrow[k];
        if (d[k] == 0) {
          if (o[k] < lo || o[k] > hi) return;
          continue;
        }
        double a = (lo - o[k]) / d[k], b = (hi - o[k]) / d[k];
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a);
        t1 = std::min(t1, b);
      }
      if (t0 < t1) out.push_back({t0, t1, id, id, -1, -1});
      return;
    }
    case CsgNode::Kind::kSphere: {
      const double R = p.r + g;
      Quadratic(d.squaredNorm(), 2 * o.dot(d), o.squaredNorm() - R * R, t);
      if (t.size() == 2) {
        std::sort(t.begin(), t.end());
        if (t[0] < t[1]) out.push_back({t[0], t[1], id, id, -1, -1});
      }
      return;
    }
    case CsgNode::Kind::kCylinder: {
      const double z0 = p.z0 - g, z1 = p.z1 + g;
      const double k = (p.r2 - p.r1) / (p.z1 - p.z0);
      // r(z) = r0 + k z (local z); the slanted side moved by g along its normal is g·√(1 + k²)
      // wider, so the grown (shrunk) frustum contains (lies in) the g-offset of the solid.
      const double r0 = p.r1 + g * std::sqrt(1 + k * k) - k * p.z0;
      if (d.z() != 0) {
        t.push_back((z0 - o.z()) / d.z());
        t.push_back((z1 - o.z()) / d.z());
      }
      // x² + y² = (r0 + k z)² along the line.
      const double ex = r0 + k * o.z(), ek = k * d.z();
      Quadratic(d.x() * d.x() + d.y() * d.y() - ek * ek, 2 * (o.x() * d.x() + o.y() * d.y() - ex * ek),
                o.x() * o.x() + o.y() * o.y() - ex * ex, t);
      if (t.empty()) return;
      FromCrossings(t, [&](double z) {
        const Vector3d q = o + z * d;
        const double rr = r0 + k * q.z();
        return q.z() >= z0 && q.z() <= z1 && rr >= 0 && q.x() * q.x() + q.y() * q.y() <= rr * rr;
      }, id, out);
      return;
    }
    case CsgNode::Kind::kTorus: {
      const double R = p.r1, r = p.r2 + g;
      // (|q|² + R² − r²)² = 4R²(qx² + qy²), q = o + z d: a quartic in z.
      const double a2 = d.squaredNorm(), a1 = 2 * o.dot(d), a0 = o.squaredNorm() + R * R - r * r;
      const double b2 = d.x() * d.x() + d.y() * d.y(), b1 = 2 * (o.x() * d.x() + o.y() * d.y()),
                   b0 = o.x() * o.x() + o.y() * o.y();
      const double c[5] = {a0 * a0 - 4 * R * R * b0, 2 * a0 * a1 - 4 * R * R * b1,
                           a1 * a1 + 2 * a0 * a2 - 4 * R * R * b2, 2 * a1 * a2, a2 * a2};
      QuarticRoots(c, t);
      if (t.empty()) return;
      FromCrossings(t, [&](double z) {
        const Vector3d q = o + z * d;
        const double rho = std::hypot(q.x(), q.y()) - R;
        return rho * rho + q.z() * q.z() <= r * r;
      }, id, out);
      return;
    }
    case CsgNode::Kind::kLinearExtrude: {
      const double z0 = p.z0 - g, z1 = p.z1 + g;
      if (d.z() != 0) {
        t.push_back((z0 - o.z()) / d.z());
        t.push_back((z1 - o.z()) / d.z());
      }
      const Vector2d o2(o.x(), o.y()), d2(d.x(), d.y());
      if (d2.squaredNorm() > 0) Crossings2(p.shape, o2, d2, p.offsetGrowth ? g : 0, t);
      if (t.empty()) return;
      FromCrossings(t, [&](double z) {
        const Vector3d q = o + z * d;
        return q.z() >= z0 && q.z() <= z1 && Inside2(p.shape, Vector2d(q.x(), q.y()), g);
      }, id, out);
      return;
    }
    case CsgNode::Kind::kRotateExtrude: {
      const double b2 = d.x() * d.x() + d.y() * d.y();
      if (b2 == 0) {
        // The line is parallel to the axis: a line of the (ρ, z) half plane.
        Crossings2(p.shape, Vector2d(std::hypot(o.x(), o.y()), o.z()), Vector2d(0, d.z()), p.offsetGrowth ? g : 0, t);
      } else {
        // ρ(z)² = q(z), quadratic; a crossing of ρ with a polygon edge n·(ρ, z) = c solves
        // nρ² q = (c − n_z z)²; circles (ρ − cx)² + (z − cz)² = r² give a quartic.
        const double q2 = b2, q1 = 2 * (o.x() * d.x() + o.y() * d.y()), q0 = o.x() * o.x() + o.y() * o.y();
        // Leaves with their frame composed (ρ-z plane ← leaf).
        // An ellipse (p − c)ᵀ M (p − c) = 1 of the (ρ, z) plane (a circle: M = I/r²). With
        // u = ρ − cx, v = z − cz: m00 ρ² + ρ L + P0 = 0, L = 2(m01 v − m00 cx), P0 = m00 cx² −
        // 2 m01 cx v + m11 v² − 1. With ρ² = q: ρ L = −(m00 q + P0), squared: q L² = (m00 q + P0)²,
        // a quartic in the ray parameter.
        auto ellipse = [&](const Vector2d& cc, const Eigen::Matrix2d& M) {
          const double m00 = M(0, 0), m01 = M(0, 1), m11 = M(1, 1), cx = cc.x();
          const double v0 = o.z() - cc.y(), v1 = d.z();  // v = v0 + v1 t
          const double l0 = 2 * (m01 * v0 - m00 * cx), l1 = 2 * m01 * v1;
          // P(t) = m00 q + m00 cx² − 2 m01 cx v + m11 v² − 1.
          const double p2 = m00 * q2 + m11 * v1 * v1;
          const double p1 = m00 * q1 - 2 * m01 * cx * v1 + 2 * m11 * v0 * v1;
          const double p0 = m00 * q0 + m00 * cx * cx - 2 * m01 * cx * v0 + m11 * v0 * v0 - 1;
          // q L² with L² = l1² t² + 2 l0 l1 t + l0².
          const double L2 = l1 * l1, L1 = 2 * l0 * l1, L0 = l0 * l0;
          const double c[5] = {p0 * p0 - q0 * L0, 2 * p0 * p1 - (q0 * L1 + q1 * L0),
                               p1 * p1 + 2 * p0 * p2 - (q0 * L2 + q1 * L1 + q2 * L0),
                               2 * p1 * p2 - (q1 * L2 + q2 * L1), p2 * p2 - q2 * L2};
          QuarticRoots(c, t);
        };
        auto circle = [&](const Vector2d& cc, double r) {
          if (r > 0) ellipse(cc, Eigen::Matrix2d::Identity() / (r * r));
        };
        // The line n·(ρ, z) = cc of a polygon edge: nρ² q = (cc − n_z z)², a quadratic.
        auto line = [&](const Vector2d& n, double cc) {
          const double u0 = cc - n.y() * o.z(), u1 = -n.y() * d.z();
          const double nr2 = n.x() * n.x();
          Quadratic(nr2 * q2 - u1 * u1, nr2 * q1 - 2 * u0 * u1, nr2 * q0 - u0 * u0, t);
          if (n.x() == 0 && d.z() != 0) t.push_back((cc / n.y() - o.z()) / d.z());
        };
        // Leaves with their frames composed into the (ρ, z) plane; the grown boundary lies on the
        // edges moved by ±g, the circles of radius |g| at the vertices, circles of radius r ± g.
        std::function<void(const Shape2C&, const Eigen::Matrix2d&, const Vector2d&)> walk =
            [&](const Shape2C& s, const Eigen::Matrix2d& A, const Vector2d& bb) {
              const Eigen::Matrix2d A2 = A * s.Ainv.inverse();
              const Vector2d b2v = A * s.b + bb;
              if (s.kind == Shape2::Kind::kPolygon) {
                for (const auto& L : s.loops)
                  for (size_t i = 0, j = L.size() - 1; i < L.size(); j = i++) {
                    const Vector2d P0 = A2 * L[j] + b2v, P1 = A2 * L[i] + b2v;
                    const Vector2d e = P1 - P0;
                    const double len = e.norm();
                    if (len == 0) continue;
                    const Vector2d n = Vector2d(e.y(), -e.x()) / len;
                    line(n, n.dot(P0));
                    if (p.offsetGrowth) {
                      line(n, n.dot(P0) + g);
                      line(n, n.dot(P0) - g);
                      circle(P0, std::fabs(g));
                    }
                  }
              } else if (s.kind == Shape2::Kind::kCircle) {
                // The leaf's circle mapped by A2: an ellipse with M = (A2 A2ᵀ)⁻¹ / r².
                const Eigen::Matrix2d M = (A2 * A2.transpose()).inverse() / (s.r * s.r);
                ellipse(b2v, M);
                const double r = s.r * Eigen::JacobiSVD<Eigen::Matrix2d>(A2).singularValues().maxCoeff();
                if (p.offsetGrowth) {
                  circle(b2v, r + std::fabs(g));
                  circle(b2v, r - std::fabs(g));
                }
              } else {
                for (const auto& k : s.children) walk(k, A2, b2v);
              }
            };
        walk(p.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero());
        // ρ is smallest where the line passes the axis: a crossing of ρ = 0 may sit there.
        t.push_back(-q1 / (2 * q2));
      }
      if (t.empty()) return;
      FromCrossings(t, [&](double z) {
        const Vector3d q = o + z * d;
        return Inside2(p.shape, Vector2d(std::hypot(q.x(), q.y()), q.z()), g);
      }, id, out);
      return;
    }
    case CsgNode::Kind::kPolyhedron: {
      if (p.bins.empty()) return;
      const double fi = std::floor((x - p.bx0) / p.bh), fj = std::floor((y - p.by0) / p.bh);
      if (!(fi >= 0 && fj >= 0 && fi < p.bnx && fj < p.bny)) return;  // (before the cast: no overflow)
      const int i = static_cast<int>(fi), j = static_cast<int>(fj);
      // Crossings with their direction: upward faces end an inside run, downward ones start it.
      struct Hit {
        double z;
        int dir;
        int32_t tri;
      };
      thread_local std::vector<Hit> hits;  // reused: this runs per pixel
      hits.clear();
      for (int32_t tIdx : p.bins[static_cast<size_t>(j) * p.bnx + i]) {
        const auto& w = p.tris[static_cast<size_t>(tIdx)];
        if (!CoversPoint(w[0].x(), w[0].y(), w[1].x(), w[1].y(), w[2].x(), w[2].y(), x, y)) continue;
        const Vector3d n = (w[1] - w[0]).cross(w[2] - w[0]);
        if (n.z() == 0) continue;
        const double z = w[0].z() - (n.x() * (x - w[0].x()) + n.y() * (y - w[0].y())) / n.z();
        hits.push_back({z, n.z() > 0 ? -1 : +1, tIdx});
      }
      std::sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) { return a.z < b.z; });
      int wind = 0;
      double start = 0;
      int32_t sTri = -1;
      for (const Hit& hh : hits) {
        const int before = wind;
        wind += hh.dir;
        if (before <= 0 && wind > 0) {
          start = hh.z;
          sTri = hh.tri;
        } else if (before > 0 && wind <= 0 && hh.z > start) {
          out.push_back({start, hh.z, id, id, sTri, hh.tri});
        }
      }
      return;
    }
    default: return;
  }
}

void PolyhedronAlongLine(const Prim& p, int32_t id, const Line& L, Ivs& out) {
  const Vector3d dn = L.d.normalized();
  const Vector3d e1 = (std::fabs(dn.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY()).cross(dn).normalized();
  const Vector3d e2 = dn.cross(e1);
  struct Hit {
    double t;
    int dir;
    int32_t tri;
  };
  thread_local std::vector<Hit> hits;  // reused: this runs per pixel
  hits.clear();
  for (int32_t tIdx = 0; tIdx < static_cast<int32_t>(p.tris.size()); ++tIdx) {
    const auto& w = p.tris[static_cast<size_t>(tIdx)];
    Eigen::Vector2d q[3];
    for (int k = 0; k < 3; ++k) {
      const Vector3d r = w[k] - L.o;
      q[k] = Eigen::Vector2d(e1.dot(r), e2.dot(r));
    }
    if (!CoversPoint(q[0].x(), q[0].y(), q[1].x(), q[1].y(), q[2].x(), q[2].y(), 0, 0)) continue;
    const Vector3d n = (w[1] - w[0]).cross(w[2] - w[0]);
    const double nd = n.dot(L.d);
    if (nd == 0) continue;
    // Along +t a face whose outward normal points along d is left, one against it entered.
    hits.push_back({n.dot(w[0] - L.o) / nd, nd > 0 ? -1 : +1, tIdx});
  }
  std::sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) { return a.t < b.t; });
  int wind = 0;
  double start = 0;
  int32_t sTri = -1;
  for (const Hit& hh : hits) {
    const int before = wind;
    wind += hh.dir;
    if (before <= 0 && wind > 0) {
      start = hh.t;
      sTri = hh.tri;
    } else if (before > 0 && wind <= 0 && hh.t > start) {
      out.push_back({start, hh.t, id, id, sTri, hh.tri});
    }
  }
}

// ---- Booleans on sorted, disjoint interval lists, regularized by eps. ----
// Removes cracks and skins thinner than kThin·eps: coincident faces, each moved by ±eps by the
// growth of its operand, leave slivers of 2·eps.
constexpr double kThin = 4;
void Regularize(Ivs& v, double eps0) {
  const double eps = kThin * eps0;
  size_t w = 0;
  for (size_t k = 0; k < v.size(); ++k) {
    if (w > 0 && v[k].lo - v[w - 1].hi < eps) {  // a crack: close it
      if (v[k].hi > v[w - 1].hi) {
        v[w - 1].hi = v[k].hi;
        v[w - 1].phi = v[k].phi;
        v[w - 1].shi = v[k].shi;
      }
      continue;
    }
    v[w++] = v[k];
  }
  v.resize(w);
  v.erase(std::remove_if(v.begin(), v.end(), [&](const Iv& a) { return a.hi - a.lo < eps; }), v.end());
}

void Union(const Ivs& a, const Ivs& b, Ivs& out) {
  out.clear();
  size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    const Iv& n = (j >= b.size() || (i < a.size() && a[i].lo <= b[j].lo)) ? a[i++] : b[j++];
    if (!out.empty() && n.lo <= out.back().hi) {
      if (n.hi > out.back().hi) {
        out.back().hi = n.hi;
        out.back().phi = n.phi;
        out.back().shi = n.shi;
      }
    } else {
      out.push_back(n);
    }
  }
}

void Intersect(const Ivs& a, const Ivs& b, Ivs& out) {
  out.clear();
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    Iv r;
    const bool la = a[i].lo >= b[j].lo;
    r.lo = la ? a[i].lo : b[j].lo;
    r.plo = la ? a[i].plo : b[j].plo;
    r.slo = la ? a[i].slo : b[j].slo;
    const bool ha = a[i].hi <= b[j].hi;
    r.hi = ha ? a[i].hi : b[j].hi;
    r.phi = ha ? a[i].phi : b[j].phi;
    r.shi = ha ? a[i].shi : b[j].shi;
    if (r.lo < r.hi) out.push_back(r);
    if (ha) ++i;
    else ++j;
  }
}

void Subtract(const Ivs& a, const Ivs& b, Ivs& out) {
  out.clear();
  size_t j = 0;
  for (const Iv& x : a) {
    Iv cur = x;
    while (j < b.size() && b[j].hi <= cur.lo) ++j;
    size_t k = j;
    bool alive = true;
    while (k < b.size() && b[k].lo < cur.hi) {
      if (b[k].lo > cur.lo) out.push_back({cur.lo, b[k].lo, cur.plo, b[k].plo, cur.slo, b[k].slo});
      if (b[k].hi >= cur.hi) {
        alive = false;
        break;
      }
      cur.lo = b[k].hi;
      cur.plo = b[k].phi;
      cur.slo = b[k].shi;
      ++k;
    }
    if (alive && cur.lo < cur.hi) out.push_back(cur);
  }
}

struct Scratch {
  std::deque<Ivs> bufs;  // a deque: growing it keeps references to earlier levels valid
  std::vector<double> t;
  int64_t tests = 0;
  Ivs& at(size_t k) {
    if (bufs.size() <= k) bufs.resize(k + 1);
    return bufs[k];
  }
};

// Does the line meet the box grown by e? (Slab test; a line parallel to a slab must lie in it.)
bool LineMeetsBox(const Line& L, const Bbox3& b, double e) {
  double t0 = -kInf, t1 = kInf;
  for (int k = 0; k < 3; ++k) {
    const double lo = b.min[k] - e, hi = b.max[k] + e;
    if (L.d[k] == 0) {
      if (L.o[k] < lo || L.o[k] > hi) return false;
      continue;
    }
    double a = (lo - L.o[k]) / L.d[k], c = (hi - L.o[k]) / L.d[k];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return false;
  }
  return true;
}

void Eval(const Compiled& c, const Node& n, const Line& L, Ivs& out, Scratch& s, size_t depth) {
  out.clear();
  const double e = c.eps + std::fabs(c.offset) + std::fabs(c.hoffset) + c.cullExtra;  // bounds are of the un-grown solid
  const double x = L.x, y = L.y;
  if (n.bounds.empty) return;
  if (L.vertical ? (x < n.bounds.min.x() - e || x > n.bounds.max.x() + e || y < n.bounds.min.y() - e ||
                    y > n.bounds.max.y() + e)
                 : !LineMeetsBox(L, n.bounds, e + 1e-9 * (1 + n.bounds.diagonal())))
    return;
  if (n.prim >= 0) {
    ++s.tests;
    PrimIntervals(c.prims[static_cast<size_t>(n.prim)], n.prim, L, out, s.t);
    return;
  }
  if (n.children.empty()) return;
  Eval(c, n.children[0], L, out, s, depth + 2);
  for (size_t k = 1; k < n.children.size(); ++k) {
    if (out.empty() && n.kind != CsgNode::Kind::kUnion) return;
    Ivs& kid = s.at(depth);
    Eval(c, n.children[k], L, kid, s, depth + 2);
    Ivs& tmp = s.at(depth + 1);
    if (n.kind == CsgNode::Kind::kUnion) Union(out, kid, tmp);
    else if (n.kind == CsgNode::Kind::kIntersection) Intersect(out, kid, tmp);
    else Subtract(out, kid, tmp);
    out.swap(tmp);
  }
  Regularize(out, c.eps);
}

// Outward normal of primitive `id` at world point w (sub: a polyhedron's triangle).
Vector3d PrimNormal(const Prim& p, const Vector3d& w, int32_t sub) {
  const Vector3d q = p.toLocal(w);
  Vector3d n(0, 0, 1);
  switch (p.kind) {
    case CsgNode::Kind::kBox: {
      double best = kInf;
      for (int k = 0; k < 3; ++k)
        for (int s : {-1, 1}) {
          const double dist = std::fabs(q[k] - (s < 0 ? p.lo[k] : p.hi[k]));
          if (dist < best) {
            best = dist;
            n = Vector3d::Zero();
            n[k] = s;
          }
        }
      break;
    }
    case CsgNode::Kind::kSphere: n = q; break;
    case CsgNode::Kind::kCylinder: {
      const double k = (p.r2 - p.r1) / (p.z1 - p.z0);
      const double rho = std::hypot(q.x(), q.y());
      const double rr = p.r1 + k * (q.z() - p.z0);
      const double side = std::fabs(rho - rr) / std::sqrt(1 + k * k);
      const double cap0 = std::fabs(q.z() - p.z0), cap1 = std::fabs(q.z() - p.z1);
      if (cap1 <= side && cap1 <= cap0) n = Vector3d(0, 0, 1);
      else if (cap0 <= side) n = Vector3d(0, 0, -1);
      else n = Vector3d(rho > 0 ? q.x() / rho : 1, rho > 0 ? q.y() / rho : 0, -k);
      break;
    }
    case CsgNode::Kind::kTorus: {
      const double rho = std::hypot(q.x(), q.y());
      const double f = rho > 0 ? (rho - p.r1) / rho : 0;
      n = Vector3d(f * q.x(), f * q.y(), q.z());
      break;
    }
    case CsgNode::Kind::kLinearExtrude: {
      double d = kInf;
      Vector2d n2(1, 0);
      Nearest2(p.shape, Vector2d(q.x(), q.y()), d, n2);
      const double cap0 = std::fabs(q.z() - p.z0), cap1 = std::fabs(q.z() - p.z1);
      if (cap1 <= d && cap1 <= cap0) n = Vector3d(0, 0, 1);
      else if (cap0 <= d) n = Vector3d(0, 0, -1);
      else n = Vector3d(n2.x(), n2.y(), 0);
      break;
    }
    case CsgNode::Kind::kRotateExtrude: {
      const double rho = std::hypot(q.x(), q.y());
      double d = kInf;
      Vector2d n2(1, 0);
      Nearest2(p.shape, Vector2d(rho, q.z()), d, n2);
      n = Vector3d(rho > 0 ? n2.x() * q.x() / rho : 0, rho > 0 ? n2.x() * q.y() / rho : 0, n2.y());
      break;
    }
    case CsgNode::Kind::kPolyhedron:
      if (sub >= 0) {
        const auto& t = p.tris[static_cast<size_t>(sub)];
        return (t[1] - t[0]).cross(t[2] - t[0]).normalized();
      }
      break;
    default: break;
  }
  return (p.nrm * n).normalized();
}

}  // namespace

Bbox3 CsgBounds(const CsgTree& tree) {
  // Bounds need no eps; compile with a zero tolerance just for them.
  Compiled c;
  const Node n = CompileNode(tree.root, Affine3{}, +1, 0.0, c);
  return n.bounds;
}

std::vector<std::pair<double, double>> CsgIntervalsAt(const CsgTree& tree, double x, double y) {
  const Compiled c = Compile(tree);
  Scratch s;
  Ivs out;
  Eval(c, c.root, Line::Vertical(x, y), out, s, 0);
  std::vector<std::pair<double, double>> r;
  for (const Iv& v : out) r.emplace_back(v.lo, v.hi);
  return r;
}

namespace {

// `polygonOk`: a $fn of 3..8 is rendered as that polygon (circles, cylinders), so no gap; the
// other primitives (spheres, tori, a revolution) stay exact in the direct path whatever $fn.
double Gap(double r, double fn, double fa, double fs, bool polygonOk = false) {
  if (!(r > 0) || (polygonOk && Polygonal(fn))) return 0;
  const int n = CircleFragments(r, fn, fa, fs);
  return r * (1 / std::cos(M_PI / n) - 1);
}

// The shape's largest circle gap, and its largest x (the radius a rotate_extrude sweeps).
double ShapeGap(const Shape2& s, const Eigen::Matrix2d& A, const Vector2d& b, double& xmax) {
  const Eigen::Matrix2d A2 = A * s.A;
  const Vector2d b2 = A * s.b + b;
  double d = 0;
  if (s.kind == Shape2::Kind::kCircle) {
    const double r = s.r * Eigen::JacobiSVD<Eigen::Matrix2d>(A2).singularValues().maxCoeff();
    d = Gap(r, s.fn, s.fa, s.fs, true);
    xmax = std::max(xmax, b2.x() + r);
  }
  for (const auto& L : s.loops)
    for (const auto& p : L) xmax = std::max(xmax, (A2 * p + b2).x());
  for (const auto& k : s.children) d = std::max(d, ShapeGap(k, A2, b2, xmax));
  return d;
}

double NodeGap(const CsgNode& n, double scale) {
  const double sc = scale * Eigen::JacobiSVD<Eigen::Matrix3d>(n.transform.A).singularValues().maxCoeff();
  double d = 0, xmax = 0;
  switch (n.kind) {
    case CsgNode::Kind::kCylinder: d = sc * Gap(std::max(n.r1, n.r2), n.fn, n.fa, n.fs, true); break;
    case CsgNode::Kind::kSphere: d = sc * 2 * Gap(n.r, n.fn, n.fa, n.fs); break;
    case CsgNode::Kind::kTorus: d = sc * (Gap(n.r2, n.fn, n.fa, n.fs) + Gap(n.r1 + n.r2, n.fn, n.fa, n.fs)); break;
    case CsgNode::Kind::kLinearExtrude:
      d = sc * ShapeGap(n.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), xmax);
      break;
    case CsgNode::Kind::kRotateExtrude:
      d = ShapeGap(n.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), xmax);
      d = sc * (d + Gap(xmax, n.fn, n.fa, n.fs));
      break;
    default: break;
  }
  for (const auto& k : n.children) d = std::max(d, NodeGap(k, sc));
  return d;
}

}  // namespace

double CsgTessellationBound(const CsgTree& tree) { return NodeGap(tree.root, 1); }

namespace {
GBuffer RenderCompiled(const Compiled& c, const Grid& grid, int32_t objectId, CsgRenderStats* stats);
}  // namespace

GBuffer RenderCsg(const CsgTree& tree, const Grid& grid, int32_t objectId, CsgRenderStats* stats) {
  return RenderCompiled(Compile(tree), grid, objectId, stats);
}

namespace {
GBuffer RenderCompiled(const Compiled& c, const Grid& grid, int32_t objectId, CsgRenderStats* stats) {
  GBuffer buf = GBuffer::Empty(grid);
  std::atomic<int64_t> hits{0}, tests{0};
  tbb::parallel_for(0, grid.ny, [&](int j) {
    Scratch s;
    Ivs out;
    int64_t h = 0;
    for (int i = 0; i < grid.nx; ++i) {
      const double x = grid.cx(i), y = grid.cy(j);
      Eval(c, c.root, Line::Vertical(x, y), out, s, 0);
      if (out.empty()) continue;
      const Iv& top = out.back();
      if (!std::isfinite(top.hi)) continue;
      ++h;
      buf.depth.at(i, j) = top.hi;
      const Prim& p = c.prims[static_cast<size_t>(top.phi)];
      Vector3d n = PrimNormal(p, Vector3d(x, y, top.hi), top.shi);
      if (n.z() < 0) n = -n;  // the top surface faces up
      buf.normal.at(i, j) = Normal3f{static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())};
      buf.object.at(i, j) = objectId;
      buf.face.at(i, j) = top.phi;
    }
    hits += h;
    tests += s.tests;
  });
  if (stats) {
    stats->pixels = grid.size();
    stats->pixelsHit = hits;
    stats->primitives = static_cast<int64_t>(c.prims.size());
    stats->primitiveTests = tests;
  }
  return buf;
}

// Perspective: pixel (u, v) looks along eye + t·R(−u, −v, 1), t the view z; what lies nearer
// than the near distance is cut away (a solid reaching it shows the cut, facing the viewer).
GBuffer RenderCompiledPerspective(const Compiled& c, const ViewRays& rays, const Grid& grid, int32_t objectId,
                                  CsgRenderStats* stats) {
  GBuffer buf = GBuffer::Empty(grid);
  std::atomic<int64_t> hits{0}, tests{0};
  const double tMax = -rays.nearMm;
  tbb::parallel_for(0, grid.ny, [&](int j) {
    Scratch s;
    Ivs out;
    int64_t h = 0;
    Line L;
    L.vertical = false;
    L.o = rays.origin;
    for (int i = 0; i < grid.nx; ++i) {
      const double u = grid.cx(i), v = grid.cy(j);
      L.d = rays.R * Vector3d(-u, -v, 1);
      Eval(c, c.root, L, out, s, 0);
      size_t k = out.size();
      while (k > 0 && !(out[k - 1].lo < tMax)) --k;
      if (k == 0) continue;
      const Iv& top = out[k - 1];
      if (!std::isfinite(top.lo) && !std::isfinite(top.hi)) continue;
      const bool cut = top.hi >= tMax;
      const double t = cut ? tMax : top.hi;
      Vector3d n(0, 0, 1);
      if (!cut) {
        const Prim& p = c.prims[static_cast<size_t>(top.phi)];
        n = rays.R.transpose() * PrimNormal(p, L.o + t * L.d, top.shi);
        if (n.dot(Vector3d(-u, -v, 1)) < 0) n = -n;  // the surface seen faces the viewer
      }
      ++h;
      buf.depth.at(i, j) = t;
      buf.normal.at(i, j) = Normal3f{static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())};
      buf.object.at(i, j) = objectId;
      buf.face.at(i, j) = top.phi;
    }
    hits += h;
    tests += s.tests;
  });
  if (stats) {
    stats->pixels = grid.size();
    stats->pixelsHit = hits;
    stats->primitives = static_cast<int64_t>(c.prims.size());
    stats->primitiveTests = tests;
  }
  return buf;
}

bool HasPolyhedron(const CsgNode& n) {
  if (n.kind == CsgNode::Kind::kPolyhedron) return true;
  if (n.kind == CsgNode::Kind::kCylinder && Polygonal(n.fn) && n.r1 != n.r2) return true;
  for (const auto& k : n.children)
    if (HasPolyhedron(k)) return true;
  return false;
}
}  // namespace

bool CsgHasConservativePlane(const CsgTree& tree) { return !HasPolyhedron(tree.root); }

GBuffer RenderCsgView(const CsgTree& tree, const ViewRays& rays, const Grid& grid, int32_t objectId,
                      CsgRenderStats* stats) {
  if (rays.IsTopOrtho()) return RenderCsg(tree, grid, objectId, stats);
  if (!rays.perspective) {
    // Orthographic: the tree in the view frame, rendered along its −z (exact: the primitives take
    // any affine frame), so the view's depth is the top of the transformed solid.
    CsgTree t = tree;
    Affine3 toView;
    toView.A = rays.R.transpose();
    toView.b = -(toView.A * rays.origin);
    t.root.transform = toView * t.root.transform;
    return RenderCsg(t, grid, objectId, stats);
  }
  return RenderCompiledPerspective(Compile(tree), rays, grid, objectId, stats);
}

bool RenderCsgConservativeMaxInto(const CsgTree& tree, GBuffer& buf) {
  if (HasPolyhedron(tree.root)) return false;
  CsgTree t = tree;
  t.hoffset = buf.grid.h * std::sqrt(0.5) * (1 + 1e-12) + kConservativeSlackMm;
  const Compiled c = Compile(t);
  // The regularization grows subtracted operands by eps (a pocket floor sits up to eps·anisotropy
  // low) and drops slivers under kThin·eps: both are given back as slack.
  const double slack = kConservativeSlackMm + (kThin + 2) * c.eps * c.maxAniso;
  Raster<double> hi = std::move(RenderCompiled(c, buf.grid, 0, nullptr).depth);
  for (double& z : hi.values())
    if (z != kNoHit) z += slack;
  buf.depthHi = std::move(hi);
  return true;
}

Status ValidateCsg(const CsgTree& tree) {
  // 2-D shapes: finite, non-singular frames, positive circle radii.
  std::function<Status(const Shape2&, const SourceLoc&)> check2 = [&](const Shape2& s, const SourceLoc& loc) -> Status {
    if (!s.A.allFinite() || !s.b.allFinite() || !std::isfinite(s.r))
      return Status(ErrorCode::kNonFinite, "2-D shape has a NaN or infinite value", loc);
    if (!(std::fabs(s.A.determinant()) > 1e-300))
      return Status(ErrorCode::kInvalidArgument, "2-D shape has a singular transform (a zero scale)", loc);
    if (s.kind == Shape2::Kind::kCircle && !(s.r > 0))
      return Status(ErrorCode::kInvalidArgument, "circle radius must be positive, got " + std::to_string(s.r), loc);
    for (const auto& L : s.loops)
      for (const auto& q : L)
        if (!q.allFinite()) return Status(ErrorCode::kNonFinite, "polygon point is NaN or infinite", loc);
    for (const auto& k : s.children) GBUF_RETURN_IF_ERROR(check2(k, loc));
    return Status::Ok();
  };
  std::function<Status(const CsgNode&)> check = [&](const CsgNode& n) -> Status {
    auto bad = [&](const std::string& what) {
      return Status(ErrorCode::kInvalidArgument, what, n.loc);
    };
    const double det = n.transform.A.determinant();
    if (!n.transform.A.allFinite() || !n.transform.b.allFinite())
      return Status(ErrorCode::kNonFinite, "transform has a NaN or infinite entry", n.loc);
    if (!(std::fabs(det) > 1e-300)) return bad("singular transform (determinant " + std::to_string(det) + ")");
    for (double v : {n.size.x(), n.size.y(), n.size.z(), n.r, n.r1, n.r2, n.h})
      if (!std::isfinite(v)) return Status(ErrorCode::kNonFinite, "a size is NaN or infinite", n.loc);
    switch (n.kind) {
      case CsgNode::Kind::kBox:
        if (!(n.size.minCoeff() > 0)) return bad("box size must be positive in x, y and z");
        break;
      case CsgNode::Kind::kSphere:
        if (!(n.r > 0)) return bad("sphere radius must be positive, got " + std::to_string(n.r));
        break;
      case CsgNode::Kind::kCylinder:
        if (!(n.h > 0)) return bad("cylinder height must be positive, got " + std::to_string(n.h));
        if (n.r1 < 0 || n.r2 < 0 || !(n.r1 + n.r2 > 0)) return bad("cylinder radii must be ≥ 0 and not both 0");
        break;
      case CsgNode::Kind::kTorus:
        if (!(n.r2 > 0) || !(n.r1 > n.r2)) return bad("torus needs 0 < r < R");
        break;
      case CsgNode::Kind::kLinearExtrude:
        if (!(n.h > 0)) return bad("linear_extrude height must be positive, got " + std::to_string(n.h));
        GBUF_RETURN_IF_ERROR(check2(n.shape, n.loc));
        break;
      case CsgNode::Kind::kRotateExtrude: {
        GBUF_RETURN_IF_ERROR(check2(n.shape, n.loc));
        double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
        Bounds2(n.shape, Eigen::Matrix2d::Identity(), Vector2d::Zero(), x0, y0, x1, y1);
        if (x0 < -1e-9 * (1 + std::fabs(x1)))
          return bad("rotate_extrude shape reaches x = " + std::to_string(x0) + " < 0 (it must lie on x ≥ 0)");
        break;
      }
      case CsgNode::Kind::kPolyhedron: {
        for (const auto& v : n.mesh.vertices)
          if (!v.allFinite()) return Status(ErrorCode::kNonFinite, "polyhedron point is NaN or infinite", n.loc);
        const MeshStats st = AnalyzeMesh(n.mesh);
        if (st.triangles == 0) return Status(ErrorCode::kNoTriangles, "polyhedron has no face", n.loc);
        if (!st.closed())
          return bad("polyhedron is not closed (" + std::to_string(st.boundaryEdges) + " boundary, " +
                     std::to_string(st.nonManifoldEdges) + " non-manifold edges)");
        break;
      }
      default: break;
    }
    for (const CsgNode& k : n.children) GBUF_RETURN_IF_ERROR(check(k));
    return Status::Ok();
  };
  return check(tree.root);
}

}  // namespace gbuf
