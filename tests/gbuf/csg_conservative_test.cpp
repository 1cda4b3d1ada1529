// The CSG conservative max plane (RenderCsgConservativeMaxInto) on every primitive turned by every
// rotation that keeps a face horizontal — the 24 rotations that permute the axes, each also turned
// about Z by an arbitrary angle, and with a scale before it — alone and as a cutter in a plate,
// against an independent oracle: the exact solid's intervals along each vertical line, in closed
// form. Under these rotations world Z is a local axis of the primitive, so the line is an
// axis-parallel line of the primitive's frame (a chord of a circle, crossings of a polygon's edges,
// a slab), written here from the primitive's definition and sharing no code with libgbuf.
//
// Checked on every cell of a 0.5 mm grid:
//  - never below: the plane is at least the oracle's top at a 5 × 5 lattice over the closed cell
//    (corners included, the points farthest from the cell's centre);
//  - no rise on horizontal faces: where the oracle's top is one height at the cell's centre, at the
//    lattice and on a circle 1.02 × the half diagonal around the centre (a planar horizontal face
//    under the whole disc the plane grows by: a box face, an extrude's cap or a side of its shape
//    turned up, a cylinder's cap, a rotate_extrude's annular flat, a pocket floor cut by any of
//    them), the plane is that height within the slack it adds by design;
//  - and on curved tops with a horizontal tangent plane, in a cell centred on it: the top point of a
//    sphere, the crest circle of an upright torus and the top of a standing one, the top line of a
//    cylinder or of each band (and round bump) of a rotate_extrude lying on its side: exact there.
#include "gbuf/csg.h"
#include "csg_builders.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace gbuf {
namespace {

using namespace testing_csg;
using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Span = std::pair<double, double>;
using Spans = std::vector<Span>;

// ---- 1-D interval sets (the oracle's own). ----
Spans Normalized(Spans v) {
  std::sort(v.begin(), v.end());
  Spans o;
  for (const Span& s : v) {
    if (!(s.first <= s.second)) continue;
    if (!o.empty() && s.first <= o.back().second) o.back().second = std::max(o.back().second, s.second);
    else o.push_back(s);
  }
  return o;
}

Spans Minus(const Spans& a, const Spans& b) {
  Spans o;
  for (Span s : a) {
    bool alive = true;
    for (const Span& c : b) {
      if (c.second <= s.first || c.first >= s.second) continue;
      if (c.first > s.first) o.push_back({s.first, c.first});
      if (c.second >= s.second) {
        alive = false;
        break;
      }
      s.first = c.second;
    }
    if (alive && s.first < s.second) o.push_back(s);
  }
  return o;
}

// ---- The 2-D shapes of the extrude and the revolution: (∪ polygons ∪ add) − sub. ----
struct Circle {
  Vector2d c;
  double r;
};
struct Shape {
  std::vector<std::vector<Vector2d>> polys;  // each filled by the even-odd rule
  std::vector<Circle> add, sub;
};

// The shape along the axis-parallel line {coordinate `fixedAxis` = c}, as intervals of the other
// coordinate.
Spans Along(const Shape& s, int fixedAxis, double c) {
  const int v = 1 - fixedAxis;
  Spans pos;
  for (const auto& P : s.polys) {
    std::vector<double> cross;
    for (size_t i = 0, j = P.size() - 1; i < P.size(); j = i++) {
      const Vector2d &a = P[j], &b = P[i];
      if ((a[fixedAxis] > c) == (b[fixedAxis] > c)) continue;
      cross.push_back(a[v] + (c - a[fixedAxis]) * (b[v] - a[v]) / (b[fixedAxis] - a[fixedAxis]));
    }
    std::sort(cross.begin(), cross.end());
    for (size_t k = 0; k + 1 < cross.size(); k += 2) pos.push_back({cross[k], cross[k + 1]});
  }
  auto chord = [&](const Circle& q, Spans& out) {
    const double e = c - q.c[fixedAxis], w2 = q.r * q.r - e * e;
    if (w2 >= 0) out.push_back({q.c[v] - std::sqrt(w2), q.c[v] + std::sqrt(w2)});
  };
  for (const Circle& q : s.add) chord(q, pos);
  Spans neg;
  for (const Circle& q : s.sub) chord(q, neg);
  return Minus(Normalized(pos), Normalized(neg));
}

bool InShape(const Shape& s, const Vector2d& p) {
  for (const Circle& q : s.sub)
    if ((p - q.c).norm() < q.r) return false;
  for (const Circle& q : s.add)
    if ((p - q.c).norm() <= q.r) return true;
  for (const auto& P : s.polys) {
    bool in = false;
    for (size_t i = 0, j = P.size() - 1; i < P.size(); j = i++)
      if ((P[i].y() > p.y()) != (P[j].y() > p.y()) &&
          p.x() < (P[j].x() - P[i].x()) * (p.y() - P[i].y()) / (P[j].y() - P[i].y()) + P[i].x())
        in = !in;
    if (in) return true;
  }
  return false;
}

// x with √(x² + c²) in [ρa, ρb]: a band of radii seen along a line at distance |c| from the axis.
void RadiiToLine(double ra, double rb, double c, Spans& out) {
  c = std::fabs(c);
  if (rb < c) return;
  const double X = std::sqrt(rb * rb - c * c), x0 = ra > c ? std::sqrt(ra * ra - c * c) : 0;
  out.push_back({-X, -x0});
  out.push_back({x0, X});
}

// ---- The primitives, each in its own frame. ----
enum class Kind { kBox, kCylinder, kExtrude, kRevolve, kSphere, kTorus };
const char* Name(Kind k) {
  static const char* n[] = {"box", "cylinder", "linear_extrude", "rotate_extrude", "sphere", "torus"};
  return n[static_cast<int>(k)];
}

constexpr double kBoxHalf[3] = {3, 2, 1.5};
constexpr double kCylR = 2, kCylHalf = 3;   // cylinder(h = 6, r = 2, center = true)
constexpr double kExtHalf = 2;              // linear_extrude(h = 4, center = true)
constexpr double kSphereR = 2.5;
constexpr double kTorusR = 3, kTorusr = 1;

// An L with a round notch in the top of its lower arm (a groove when that side faces up) and a
// round hole through its upright arm.
Shape ExtrudeShape() {
  Shape s;
  s.polys = {{{-3, -2}, {3, -2}, {3, 0}, {0, 0}, {0, 2}, {-3, 2}}};
  s.sub = {{{1.5, 0}, 0.7}, {{-1.5, -1}, 0.5}};
  return s;
}
// A stepped shaft in (ρ, y): radius 3 for y in [−2, −1], radius 1.5 up to y = 2, with a round
// ring (a torus section) on the shaft at y = 1 reaching radius 2.7.
Shape RevolveShape() {
  Shape s;
  s.polys = {{{0, -2}, {3, -2}, {3, -1}, {1.5, -1}, {1.5, 2}, {0, 2}}};
  s.add = {{{2.2, 1}, 0.5}};
  return s;
}

Shape2 Poly2(const std::vector<Vector2d>& p) {
  Shape2 s;
  s.loops = {p};
  return s;
}
Shape2 Circle2(const Circle& q) {
  Shape2 s;
  s.kind = Shape2::Kind::kCircle;
  s.r = q.r;
  s.b = q.c;
  return s;
}

CsgNode Node(Kind k) {
  CsgNode n;
  switch (k) {
    case Kind::kBox: return Box(2 * kBoxHalf[0], 2 * kBoxHalf[1], 2 * kBoxHalf[2], true);
    case Kind::kCylinder:
      n.kind = CsgNode::Kind::kCylinder;
      n.h = 2 * kCylHalf;
      n.r1 = n.r2 = kCylR;
      n.center = true;
      return n;
    case Kind::kExtrude: {
      const Shape s = ExtrudeShape();
      n.kind = CsgNode::Kind::kLinearExtrude;
      n.h = 2 * kExtHalf;
      n.center = true;
      n.shape.kind = Shape2::Kind::kDifference;
      n.shape.children = {Poly2(s.polys[0]), Circle2(s.sub[0]), Circle2(s.sub[1])};
      return n;
    }
    case Kind::kRevolve: {
      const Shape s = RevolveShape();
      n.kind = CsgNode::Kind::kRotateExtrude;
      n.shape.kind = Shape2::Kind::kUnion;
      n.shape.children = {Poly2(s.polys[0]), Circle2(s.add[0])};
      return n;
    }
    case Kind::kSphere:
      n.kind = CsgNode::Kind::kSphere;
      n.r = kSphereR;
      return n;
    case Kind::kTorus:
      n.kind = CsgNode::Kind::kTorus;
      n.r1 = kTorusR;
      n.r2 = kTorusr;
      return n;
  }
  return n;
}

// The primitive along the local line through q0 parallel to axis k, as intervals of q_k.
Spans LocalSpans(Kind kind, const Vector3d& q0, int k) {
  const int i = (k + 1) % 3, j = (k + 2) % 3;  // the fixed coordinates
  Spans o;
  switch (kind) {
    case Kind::kBox:
      if (std::fabs(q0[i]) <= kBoxHalf[i] && std::fabs(q0[j]) <= kBoxHalf[j]) o.push_back({-kBoxHalf[k], kBoxHalf[k]});
      break;
    case Kind::kCylinder:
      if (k == 2) {
        if (std::hypot(q0.x(), q0.y()) <= kCylR) o.push_back({-kCylHalf, kCylHalf});
      } else {
        const double c = q0[1 - k], w2 = kCylR * kCylR - c * c;
        if (std::fabs(q0.z()) <= kCylHalf && w2 >= 0) o.push_back({-std::sqrt(w2), std::sqrt(w2)});
      }
      break;
    case Kind::kExtrude: {
      const Shape s = ExtrudeShape();
      if (k == 2) {
        if (InShape(s, Vector2d(q0.x(), q0.y()))) o.push_back({-kExtHalf, kExtHalf});
      } else if (std::fabs(q0.z()) <= kExtHalf) {
        o = Along(s, 1 - k, q0[1 - k]);  // k = 0: the line y = q0.y, over x
      }
      break;
    }
    case Kind::kRevolve: {
      const Shape s = RevolveShape();
      if (k == 2) {
        o = Along(s, 0, std::hypot(q0.x(), q0.y()));  // the profile's line ρ = const, over its y
      } else {
        for (const Span& r : Along(s, 1, q0.z())) RadiiToLine(std::max(0.0, r.first), r.second, q0[1 - k], o);
      }
      break;
    }
    case Kind::kSphere: {
      const double w2 = kSphereR * kSphereR - q0[i] * q0[i] - q0[j] * q0[j];
      if (w2 >= 0) o.push_back({-std::sqrt(w2), std::sqrt(w2)});
      break;
    }
    case Kind::kTorus:
      if (k == 2) {
        const double e = std::hypot(q0.x(), q0.y()) - kTorusR, w2 = kTorusr * kTorusr - e * e;
        if (w2 >= 0) o.push_back({-std::sqrt(w2), std::sqrt(w2)});
      } else {
        const double v2 = kTorusr * kTorusr - q0.z() * q0.z();
        if (v2 >= 0) RadiiToLine(kTorusR - std::sqrt(v2), kTorusR + std::sqrt(v2), q0[1 - k], o);
      }
      break;
  }
  return Normalized(o);
}

// World x = R·diag(D)·q + b.
struct Placement {
  Matrix3d R;
  Vector3d D;
  Vector3d b;
};

// The placed primitive along the world's vertical line through (x, y), as world z intervals.
Spans WorldSpans(Kind kind, const Placement& pl, double x, double y) {
  const Vector3d q0 = (pl.R.transpose() * (Vector3d(x, y, 0) - pl.b)).cwiseQuotient(pl.D);
  const Vector3d dq = (pl.R.transpose() * Vector3d::UnitZ()).cwiseQuotient(pl.D);  // per world mm of z
  int k = 0;
  for (int a = 1; a < 3; ++a)
    if (std::fabs(dq[a]) > std::fabs(dq[k])) k = a;
  Spans o;
  for (const Span& s : LocalSpans(kind, q0, k)) {
    const double z0 = (s.first - q0[k]) / dq[k], z1 = (s.second - q0[k]) / dq[k];
    o.push_back({std::min(z0, z1), std::max(z0, z1)});
  }
  return Normalized(o);
}

// The plate the cutters cut: [−5, 5]² × [−7, 0.3].
constexpr double kPlateHalf = 5, kPlateLo = -7, kPlateHi = 0.3;

double OracleTop(Kind kind, const Placement& pl, bool cutter, double x, double y) {
  Spans s = WorldSpans(kind, pl, x, y);
  if (cutter) {
    const Spans plate = std::fabs(x) <= kPlateHalf && std::fabs(y) <= kPlateHalf ? Spans{{kPlateLo, kPlateHi}} : Spans{};
    s = Minus(plate, s);
  }
  return s.empty() ? -INFINITY : s.back().second;
}

// The 24 rotations that permute the axes (signed permutation matrices of determinant +1).
std::vector<Matrix3d> AxisRotations() {
  std::vector<Matrix3d> out;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int sg = 0; sg < 8; ++sg) {
      Matrix3d M = Matrix3d::Zero();
      for (int c = 0; c < 3; ++c) M(p[c], c) = (sg >> c & 1) ? -1 : 1;
      if (M.determinant() > 0) out.push_back(M);
    }
  return out;
}

Matrix3d RotZ(double deg) {
  const double a = deg * M_PI / 180;
  Matrix3d R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}

// The conservative plane of one cell centred at (cx, cy).
double PlaneAt(const CsgTree& t, double cx, double cy, double h) {
  GBuffer b = GBuffer::Empty(Grid{cx - h / 2, cy - h / 2, h, 1, 1});
  EXPECT_TRUE(RenderCsgConservativeMaxInto(t, b));
  return b.depthHi.at(0, 0);
}

TEST(CsgConservative, HorizontalFacesOfTurnedPrimitives) {
  constexpr double kH = 0.5;                                 // grid pitch, mm
  const double halfDiag = kH * std::sqrt(0.5);
  // The oracle and the renderer round differently in the turned frames (~1e-14 mm here).
  constexpr double kBelowTol = 1e-9;
  // What the plane adds by design over a flat: kConservativeSlackMm + 6·eps (eps = 1e-9 × (1 + the
  // largest coordinate, ≤ 8 mm here)), and the lying primitives' 2·eps widenings: ≤ 1.3e-7 mm.
  constexpr double kRiseTol = 2e-7;
  const Grid g{-5.5, -5.5, kH, 22, 22};
  const Vector3d b(0.137, -0.219, 0.05);
  const std::vector<Matrix3d> rots = AxisRotations();
  ASSERT_EQ(rots.size(), 24u);
  int failures = 0;
  auto fail = [&](const std::string& what) {
    if (++failures <= 400) ADD_FAILURE() << what;
  };
  int64_t cells = 0, flatCells[6] = {0, 0, 0, 0, 0, 0}, curved = 0;
  for (int kk = 0; kk < 6; ++kk) {
    const Kind kind = static_cast<Kind>(kk);
    // Scales that keep the primitive the same kind (a revolution or torus evenly about its axis).
    const Vector3d scale = kind == Kind::kSphere ? Vector3d(1.2, 1.2, 1.2)
                           : kind == Kind::kRevolve || kind == Kind::kTorus ? Vector3d(1.2, 1.2, 0.9)
                                                                            : Vector3d(1.25, 0.8, 1.1);
    for (int variant = 0; variant < 3; ++variant)
      for (size_t ri = 0; ri < rots.size(); ++ri) {
        const double deg = variant == 0 ? 0 : variant == 1 ? 37 : 111.3;
        const Placement pl{RotZ(deg) * rots[ri], variant == 2 ? scale : Vector3d(1, 1, 1), b};
        Affine3 T;
        T.A = pl.R * pl.D.asDiagonal();
        T.b = pl.b;
        const CsgNode placed = Moved(Node(kind), T);
        for (bool cutter : {false, true}) {
          const std::string tag = std::string(Name(kind)) + (cutter ? " (cutter)" : "") + " rotation " +
                                  std::to_string(ri) + " about Z " + std::to_string(deg) +
                                  (variant == 2 ? " scaled" : "");
          const CsgTree t = cutter ? Tree(Op(CsgNode::Kind::kDifference,
                                             {Moved(Box(2 * kPlateHalf, 2 * kPlateHalf, kPlateHi - kPlateLo),
                                                    Affine3::Translate(-kPlateHalf, -kPlateHalf, kPlateLo)),
                                              placed}))
                                   : Tree(placed);
          GBuffer buf = GBuffer::Empty(g);
          ASSERT_TRUE(RenderCsgConservativeMaxInto(t, buf));
          int64_t flats = 0;
          for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i) {
              const double cx = g.cx(i), cy = g.cy(j), hi = buf.depthHi.at(i, j);
              const double zc = OracleTop(kind, pl, cutter, cx, cy);
              double mx = -INFINITY;
              bool flat = std::isfinite(zc);
              for (int a = 0; a <= 4; ++a)
                for (int q = 0; q <= 4; ++q) {
                  const double z = OracleTop(kind, pl, cutter, g.x0 + (i + a / 4.0) * kH, g.y0 + (j + q / 4.0) * kH);
                  mx = std::max(mx, z);
                  flat = flat && std::fabs(z - zc) <= 1e-12;
                }
              if (mx == -INFINITY) continue;
              ++cells;
              if (hi == kNoHit || hi < mx - kBelowTol) {
                fail(tag + ": cell " + std::to_string(i) + " " + std::to_string(j) + " plane " + std::to_string(hi) +
                     " below the top " + std::to_string(mx));
                continue;
              }
              for (int a = 0; a < 32 && flat; ++a) {
                const double ang = 2 * M_PI * a / 32, rr = 1.02 * halfDiag;
                flat = std::fabs(OracleTop(kind, pl, cutter, cx + rr * std::cos(ang), cy + rr * std::sin(ang)) - zc) <= 1e-12;
              }
              if (!flat) continue;
              ++flats;
              // A cutter scaled unevenly across the shape (an elliptic pocket) is shrunk through its
              // shape's anisotropic frame, by more than the disc near its walls (csg.h): there only
              // "never below" holds.
              if (hi - zc > kRiseTol && !(cutter && variant == 2))
                fail(tag + ": flat at " + std::to_string(zc) + " in cell " + std::to_string(i) + " " +
                     std::to_string(j) + " rises to " + std::to_string(hi) + " (+" + std::to_string(hi - zc) + ")");
            }
          flatCells[kk] += flats;
          // Every placement of a box or an extrude, alone or cutting, has a horizontal face.
          if ((kind == Kind::kBox || kind == Kind::kExtrude) && flats < 4)
            fail(tag + ": only " + std::to_string(flats) + " cells on a horizontal face");
          if (cutter) continue;
          // Curved tops with a horizontal tangent plane, in a cell centred on them.
          const Vector3d axis = T.A.col(2).normalized();  // the primitive's local Z in the world
          const bool standing = std::fabs(axis.z()) > 0.5;
          std::vector<Vector2d> at;
          std::vector<double> expect;
          auto onAxis = [&](double s, double z) {
            const Vector3d p = b + s * T.A.col(2);
            at.emplace_back(p.x(), p.y());
            expect.push_back(z);
          };
          const double radial = pl.D.x();  // the scales keep D_x = D_y where it matters below
          if (kind == Kind::kSphere) onAxis(0, b.z() + kSphereR * pl.D.x());
          if (kind == Kind::kTorus && standing)
            for (double phi : {0.3, 2.0, 4.4}) {
              const Vector3d p = b + kTorusR * (T.A.col(0) * std::cos(phi) + T.A.col(1) * std::sin(phi));
              at.emplace_back(p.x(), p.y());
              expect.push_back(b.z() + kTorusr * std::fabs(T.A(2, 2)));
            }
          if (kind == Kind::kTorus && !standing) onAxis(0, b.z() + (kTorusR + kTorusr) * radial);
          if (kind == Kind::kCylinder && !standing) {
            int up = 0;  // the local axis that points along world Z: its scale is the height's
            for (int a = 1; a < 3; ++a)
              if (std::fabs(T.A(2, a)) > std::fabs(T.A(2, up))) up = a;
            for (double s : {-1.5, 0.0, 2.0}) onAxis(s, b.z() + kCylR * pl.D[up]);
          }
          if (kind == Kind::kRevolve && !standing) {
            onAxis(-1.5, b.z() + 3 * radial);    // the flange's band
            onAxis(0.0, b.z() + 1.5 * radial);   // the shaft's band
            onAxis(1.0, b.z() + 2.7 * radial);   // the top of the round ring
          }
          for (size_t k = 0; k < at.size(); ++k) {
            ++curved;
            const double hi = PlaneAt(t, at[k].x(), at[k].y(), kH);
            const double top = OracleTop(kind, pl, false, at[k].x(), at[k].y());
            if (std::fabs(top - expect[k]) > 1e-9) fail(tag + ": the oracle's top " + std::to_string(top) + " is not " + std::to_string(expect[k]));
            if (hi < expect[k] - kBelowTol || hi - expect[k] > kRiseTol)
              fail(tag + ": curved top " + std::to_string(expect[k]) + " at " + std::to_string(at[k].x()) + " " +
                   std::to_string(at[k].y()) + " gives " + std::to_string(hi));
          }
        }
      }
  }
  EXPECT_EQ(failures, 0);
  EXPECT_GT(cells, 100000);
  // Horizontal faces seen: every box and extrude placement, the cylinder's caps and the revolution's
  // flats where they stand upright.
  for (Kind k : {Kind::kBox, Kind::kCylinder, Kind::kExtrude, Kind::kRevolve}) EXPECT_GT(flatCells[static_cast<int>(k)], 1000) << Name(k);
  EXPECT_GT(curved, 300);
}

}  // namespace
}  // namespace gbuf
