#include "render/cross_scan.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "gbuf/predicates.h"

namespace render {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A triangle edge with its endpoints in canonical order (p left of q, or below it when
// vertical), so every value computed along it is a function of the edge alone: two triangles
// sharing it get bit-identical boundary values and crossing points.
struct Edge {
  Vec2 p, q;
  double slope = 0;     // dy/dx (unused when vertical)
  double invSlope = 0;  // dx/dy (unused when horizontal)
  // Derived on use rather than stored: the scene's edges are touched once per render, and a
  // smaller edge is fewer fresh pages (which cost more than the comparisons).
  bool Vertical() const { return p.x == q.x; }
  bool Horizontal() const { return p.y == q.y; }
  double Ymin() const { return std::min(p.y, q.y); }
  double Ymax() const { return std::max(p.y, q.y); }
  double YAt(double x) const { return p.y + (x - p.x) * slope; }
  double XAt(double y) const { return p.x + (y - p.y) * invSlope; }
};

bool Less(const Vec2& a, const Vec2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); }
bool Same(const Vec2& a, const Vec2& b) { return a.x == b.x && a.y == b.y; }

Edge MakeEdge(const Vec2& a, const Vec2& b) {
  Edge e;
  e.p = Less(a, b) ? a : b;
  e.q = Less(a, b) ? b : a;
  if (!e.Vertical()) e.slope = (e.q.y - e.p.y) / (e.q.x - e.p.x);
  if (!e.Horizontal()) e.invSlope = (e.q.x - e.p.x) / (e.q.y - e.p.y);
  return e;
}

struct Tri {
  Vec2 v[3];
  int32_t e[3] = {-1, -1, -1};
  int8_t nLo = 0, nHi = 0;
  int32_t lo[2] = {-1, -1}, hi[2] = {-1, -1};  // edges bounding y from below / above
  double ymin = 0, ymax = 0;
  double a = 0, b = 0, c = 0;  // depth
  double Depth(double x, double y) const { return a * x + b * y + c; }
};

struct Prepared {
  std::vector<Edge> edges;
  std::vector<Tri> tris;
  std::vector<int32_t> live;  // indices of triangles with non-zero area
};

Prepared Prepare(const XsScene& s, XsStats& st) {
  Prepared pr;
  const size_t n = s.triangles.size();
  pr.tris.resize(n);
  // Edge ids by vertex pair (sorted keys: deterministic).
  std::vector<std::pair<uint64_t, int32_t>> keys;
  keys.reserve(3 * n);
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = s.triangles[t];
    Tri& T = pr.tris[t];
    for (int k = 0; k < 3; ++k) T.v[k] = s.vertices[static_cast<size_t>(tri[k])];
    const int o = gbuf::Orient2dSign(T.v[0].x, T.v[0].y, T.v[1].x, T.v[1].y, T.v[2].x, T.v[2].y);
    bool finite = true;
    for (int k = 0; k < 3; ++k) finite = finite && std::isfinite(T.v[k].x) && std::isfinite(T.v[k].y);
    const auto& d = s.depth[t];
    finite = finite && std::isfinite(d[0]) && std::isfinite(d[1]) && std::isfinite(d[2]);
    if (o == 0 || !finite) {
      ++st.degenerate;
      continue;
    }
    T.a = d[0];
    T.b = d[1];
    T.c = d[2];
    pr.live.push_back(static_cast<int32_t>(t));
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = static_cast<uint32_t>(tri[k]), j = static_cast<uint32_t>(tri[(k + 1) % 3]);
      const uint64_t key = (static_cast<uint64_t>(std::min(i, j)) << 32) | std::max(i, j);
      keys.push_back({key, static_cast<int32_t>(3 * t + k)});
    }
  }
  // The keys are distinct (the slot breaks ties), so the order is the same on any schedule.
  tbb::parallel_sort(keys.begin(), keys.end());
  // Reserved: growing the vector edge by edge re-allocates and copies it a score of times.
  pr.edges.reserve(keys.size());
  for (size_t i = 0; i < keys.size(); ++i) {
    if (i == 0 || keys[i].first != keys[i - 1].first) {
      const int32_t slot = keys[i].second;
      const Tri& T = pr.tris[static_cast<size_t>(slot / 3)];
      const int k = slot % 3;
      pr.edges.push_back(MakeEdge(T.v[k], T.v[(k + 1) % 3]));
    }
    const int32_t slot = keys[i].second;
    pr.tris[static_cast<size_t>(slot / 3)].e[slot % 3] = static_cast<int32_t>(pr.edges.size() - 1);
  }
  for (const int32_t t : pr.live) {
    Tri& T = pr.tris[static_cast<size_t>(t)];
    T.ymin = std::min({T.v[0].y, T.v[1].y, T.v[2].y});
    T.ymax = std::max({T.v[0].y, T.v[1].y, T.v[2].y});
    for (int k = 0; k < 3; ++k) {
      const Edge& e = pr.edges[static_cast<size_t>(T.e[k])];
      if (e.Vertical()) continue;
      const Vec2& w = T.v[(k + 2) % 3];
      // w above the edge's line (larger y): the edge bounds the triangle from below.
      if (gbuf::Orient2dSign(e.p.x, e.p.y, e.q.x, e.q.y, w.x, w.y) > 0) {
        T.lo[T.nLo++] = T.e[k];
      } else {
        T.hi[T.nHi++] = T.e[k];
      }
    }
  }
  return pr;
}

struct CellTri {
  int32_t t;
  double xl, xr;  // the triangle's x-extent within the band
};

struct LocalPiece {
  int32_t tri;
  int32_t first, count;
  double area, mx, my;
};

struct RowOut {
  std::vector<int32_t> counts;  // fragments per pixel
  std::vector<XsFragment> frags;
  std::vector<XsPiece> pieces;
  std::vector<Vec2> points;
  std::vector<XsPiece> hidden;
  XsStats st;
};

struct Bound {
  double ya, ym, yb;
  int32_t tri;
  int32_t isHi;
};

struct HiddenRun {
  int32_t tri;
  size_t bot, top;  // bound indices
};

class RowScanner {
 public:
  RowScanner(const Prepared& pr, int width, const XsOptions& o)
      : pr_(pr),
        width_(width),
        recordHidden_(o.recordHidden),
        keepPieces_(o.pieces),
        onPixel_(o.pieces ? nullptr : &o.onPixel),
        slotOf_(pr.tris.size(), -1) {}

  void Row(int r, const int32_t* tris, size_t n, RowOut& out) {
    const double Y0 = r, Y1 = r + 1.0;
    entries_.clear();
    for (size_t i = 0; i < n; ++i) {
      const int32_t t = tris[i];
      const Tri& T = pr_.tris[static_cast<size_t>(t)];
      double xl = kInf, xr = -kInf;
      for (int k = 0; k < 3; ++k)
        if (T.v[k].y >= Y0 && T.v[k].y <= Y1) {
          xl = std::min(xl, T.v[k].x);
          xr = std::max(xr, T.v[k].x);
        }
      for (int k = 0; k < 3; ++k) {
        const Edge& e = pr_.edges[static_cast<size_t>(T.e[k])];
        if (e.Horizontal()) continue;
        for (const double Y : {Y0, Y1})
          if (e.Ymin() < Y && Y < e.Ymax()) {
            const double x = e.XAt(Y);
            xl = std::min(xl, x);
            xr = std::max(xr, x);
          }
      }
      if (!(xl < xr) || xr <= 0 || xl >= width_) continue;
      const int c0 = static_cast<int>(std::floor(std::max(xl, 0.0)));
      const int c1 = static_cast<int>(std::min<double>(width_ - 1, std::ceil(std::min<double>(xr, width_)) - 1));
      for (int c = c0; c <= c1; ++c) entries_.push_back({c, {t, xl, xr}});
    }
    // Counting sort by column (stable: triangle order kept within a cell).
    colStart_.assign(static_cast<size_t>(width_) + 1, 0);
    for (const auto& e : entries_) ++colStart_[static_cast<size_t>(e.first) + 1];
    for (int c = 0; c < width_; ++c) colStart_[static_cast<size_t>(c) + 1] += colStart_[static_cast<size_t>(c)];
    sorted_.resize(entries_.size());
    fill_.assign(colStart_.begin(), colStart_.end() - 1);
    for (const auto& e : entries_) sorted_[static_cast<size_t>(fill_[static_cast<size_t>(e.first)]++)] = e.second;
    out.counts.assign(static_cast<size_t>(width_), 0);
    for (int c = 0; c < width_; ++c) {
      const int32_t b = colStart_[static_cast<size_t>(c)], e = colStart_[static_cast<size_t>(c) + 1];
      if (b == e) continue;
      Cell(c, r, &sorted_[static_cast<size_t>(b)], static_cast<size_t>(e - b), out);
    }
  }

 private:
  double Lo(const Tri& T, double x, double Y0, double Y1) const {
    double m = -kInf;
    for (int i = 0; i < T.nLo; ++i) m = std::max(m, pr_.edges[static_cast<size_t>(T.lo[i])].YAt(x));
    return std::clamp(m, Y0, Y1);
  }
  double Hi(const Tri& T, double x, double Y0, double Y1) const {
    double m = kInf;
    for (int i = 0; i < T.nHi; ++i) m = std::min(m, pr_.edges[static_cast<size_t>(T.hi[i])].YAt(x));
    return std::clamp(m, Y0, Y1);
  }

  void AddPoly(int32_t tri, const Vec2* p, int np, double X0, double Y0, bool hidden) {
    if (!hidden && !keepPieces_) {
      // Fragments only: the polygon's moments go straight into its triangle's sums.
      local_.resize(static_cast<size_t>(np));
      for (int i = 0; i < np; ++i) local_[static_cast<size_t>(i)] = {p[i].x - X0, p[i].y - Y0};
      double a, mx, my;
      PolygonMoments(local_.data(), np, a, mx, my);
      if (a > 0) Accumulate(tri, a, mx, my);
      return;
    }
    // Drop exact repeats (zero-height sides) so every edge of a piece has a direction.
    const int32_t first = static_cast<int32_t>(cellPoints_.size());
    for (int i = 0; i < np; ++i) {
      if (cellPoints_.size() > static_cast<size_t>(first) && Same(cellPoints_.back(), p[i])) continue;
      cellPoints_.push_back(p[i]);
    }
    while (cellPoints_.size() > static_cast<size_t>(first) + 1 && Same(cellPoints_.back(), cellPoints_[static_cast<size_t>(first)]))
      cellPoints_.pop_back();
    const int32_t count = static_cast<int32_t>(cellPoints_.size()) - first;
    if (count < 3) {
      cellPoints_.resize(static_cast<size_t>(first));
      return;
    }
    // Moments relative to the cell's corner (the points are within a pixel of it).
    local_.resize(static_cast<size_t>(count));
    for (int i = 0; i < count; ++i)
      local_[static_cast<size_t>(i)] = {cellPoints_[static_cast<size_t>(first + i)].x - X0, cellPoints_[static_cast<size_t>(first + i)].y - Y0};
    double a, mx, my;
    PolygonMoments(local_.data(), count, a, mx, my);
    if (!(a > 0)) {
      cellPoints_.resize(static_cast<size_t>(first));
      return;
    }
    (hidden ? cellHidden_ : cellPieces_).push_back({tri, first, count, a, mx + X0 * a, my + Y0 * a});
  }

  // Adds a piece's area and first moments (relative to the cell's corner) to its triangle's sums.
  void Accumulate(int32_t tri, double a, double mx, double my) {
    const size_t i = static_cast<size_t>(slotOf_[static_cast<size_t>(tri)]);
    accA_[i] += a;
    accX_[i] += mx;
    accY_[i] += my;
    ++accN_[i];
  }

  void Trap(int32_t tri, double xa, double xb, const Bound& bot, const Bound& top, double X0, double Y0, bool hidden) {
    if (!hidden && !keepPieces_) {
      // A trapezoid with vertical sides at xa < xb: height h and mid-line s (relative to the
      // cell's corner) linear in x. Area w·(h0 + h1)/2, ∫x = ∫(xa + u)·h, ∫y = ∫h·s.
      const double w = xb - xa;
      const double h0 = top.ya - bot.ya, h1 = top.yb - bot.yb;
      const double s0 = 0.5 * ((top.ya - Y0) + (bot.ya - Y0)), s1 = 0.5 * ((top.yb - Y0) + (bot.yb - Y0));
      const double a = 0.5 * w * (h0 + h1);
      if (!(a > 0)) return;
      const double u0 = xa - X0;
      const double mx = u0 * a + w * w * (h0 + 2 * h1) / 6;
      const double my = w * (2 * h0 * s0 + h0 * s1 + h1 * s0 + 2 * h1 * s1) / 6;
      Accumulate(tri, a, mx, my);
      return;
    }
    const Vec2 p[4] = {{xa, bot.ya}, {xb, bot.yb}, {xb, top.yb}, {xa, top.ya}};
    AddPoly(tri, p, 4, X0, Y0, hidden);
  }

  void Cell(int c, int r, const CellTri* L, size_t k, RowOut& out);
  // The cell's visible pieces as they are, grouped into fragments by triangle.
  void EmitPieces(int c, RowOut& out);
  // Joins trapezoids of one triangle in consecutive slabs whose shared side matches bit for bit
  // and whose bottom and top continue on exactly one line each (exact orientation test): the
  // union is then exactly one trapezoid. Fewer pieces, the same region.
  void Merge(std::vector<LocalPiece>& pieces);
  // A triangle hidden all over the cell: its slab pieces replaced by its one clipped polygon.
  void MergeHidden(int c, int r, const CellTri* L, size_t k);
  // The polygon of triangle L's part in the cell (lower chain, then upper chain back).
  void CellPolygon(const CellTri& L, double X0, double X1, double Y0, double Y1, std::vector<Vec2>& poly);

  const Prepared& pr_;
  int width_;
  bool recordHidden_;
  bool keepPieces_;
  const XsOptions::PixelFn* onPixel_;  // fragments only: handed each cell's fragments, if set
  std::vector<XsFragment> cellFrags_;
  // slotOf_ maps a triangle to its place in the cell's list (set for the cell's triangles
  // only). Fragments only: per place, the sums of the triangle's pieces.
  std::vector<int32_t> slotOf_;
  std::vector<double> accA_, accX_, accY_;
  std::vector<int32_t> accN_;
  std::vector<std::pair<int, CellTri>> entries_;
  std::vector<int32_t> colStart_, fill_;
  std::vector<CellTri> sorted_;
  std::vector<double> events_;
  std::vector<uint8_t> cover_;
  std::vector<std::array<double, 3>> cellDepth_;  // per slot: the triangle's depth (a, b, c)
  std::vector<int32_t> cellEdges_;
  struct SweepEdge {
    const Edge* e;
    int32_t id;
  };
  std::vector<SweepEdge> sweepEdges_;
  std::vector<Bound> bounds_;
  std::vector<int32_t> active_, survivors_, order_;
  std::vector<double> depthAt_;
  std::vector<Vec2> lower_, upper_, poly_, polyB_, local_;
  std::vector<double> xs_;
  std::vector<HiddenRun> hruns_;
  std::vector<LocalPiece> cellPieces_, cellHidden_;
  std::vector<Vec2> cellPoints_;
};

void RowScanner::CellPolygon(const CellTri& L, double X0, double X1, double Y0, double Y1, std::vector<Vec2>& poly) {
  const Tri& T = pr_.tris[static_cast<size_t>(L.t)];
  poly.clear();
  const double xa = std::max(X0, L.xl), xb = std::min(X1, L.xr);
  if (!(xa < xb)) return;
  xs_.clear();
  xs_.push_back(xa);
  xs_.push_back(xb);
  for (int j = 0; j < 3; ++j)
    if (T.v[j].x > xa && T.v[j].x < xb && T.v[j].y >= Y0 && T.v[j].y <= Y1) xs_.push_back(T.v[j].x);
  for (int j = 0; j < 3; ++j) {
    const Edge& e = pr_.edges[static_cast<size_t>(T.e[j])];
    if (e.Horizontal()) continue;
    for (const double Y : {Y0, Y1})
      if (e.Ymin() < Y && Y < e.Ymax()) {
        const double x = e.XAt(Y);
        if (x > xa && x < xb) xs_.push_back(x);
      }
  }
  std::sort(xs_.begin(), xs_.end());
  xs_.erase(std::unique(xs_.begin(), xs_.end()), xs_.end());
  upper_.clear();
  for (const double x : xs_) {
    poly.push_back({x, Lo(T, x, Y0, Y1)});
    upper_.push_back({x, Hi(T, x, Y0, Y1)});
  }
  for (size_t i = upper_.size(); i-- > 0;) poly.push_back(upper_[i]);
}

void RowScanner::Merge(std::vector<LocalPiece>& pieces) {
  if (pieces.size() < 2) return;
  auto pt = [&](const LocalPiece& p, int i) -> Vec2& { return cellPoints_[static_cast<size_t>(p.first + i)]; };
  auto collinear = [](const Vec2& a, const Vec2& b, const Vec2& c) { return gbuf::Orient2dSign(a.x, a.y, b.x, b.y, c.x, c.y) == 0; };
  size_t n = 0;
  for (size_t i = 0; i < pieces.size(); ++i) {
    const LocalPiece& P = pieces[i];
    bool merged = false;
    if (P.count == 4 && pt(P, 0).x == pt(P, 3).x && pt(P, 1).x == pt(P, 2).x) {
      // The joined pieces come from the slab just before; look back a little way only.
      for (size_t j = n, seen = 0; j-- > 0 && seen < 32; ++seen) {
        LocalPiece& Q = pieces[j];
        if (Q.tri != P.tri || Q.count != 4) continue;
        if (!Same(pt(Q, 1), pt(P, 0)) || !Same(pt(Q, 2), pt(P, 3))) continue;
        if (!collinear(pt(Q, 0), pt(Q, 1), pt(P, 1)) || !collinear(pt(Q, 3), pt(Q, 2), pt(P, 2))) continue;
        pt(Q, 1) = pt(P, 1);
        pt(Q, 2) = pt(P, 2);
        Q.area += P.area;
        Q.mx += P.mx;
        Q.my += P.my;
        merged = true;
        break;
      }
    }
    if (!merged) pieces[n++] = P;
  }
  pieces.resize(n);
}

void RowScanner::MergeHidden(int c, int r, const CellTri* L, size_t k) {
  const double X0 = c, X1 = c + 1.0, Y0 = r, Y1 = r + 1.0;
  for (size_t i = 0; i < k; ++i) {
    const int32_t t = L[i].t;
    bool visible = false, hidden = false;
    for (const LocalPiece& p : cellPieces_) visible = visible || p.tri == t;
    for (const LocalPiece& p : cellHidden_) hidden = hidden || p.tri == t;
    if (visible || !hidden) continue;
    cellHidden_.erase(std::remove_if(cellHidden_.begin(), cellHidden_.end(), [t](const LocalPiece& p) { return p.tri == t; }),
                      cellHidden_.end());
    CellPolygon(L[i], X0, X1, Y0, Y1, poly_);
    AddPoly(t, poly_.data(), static_cast<int>(poly_.size()), X0, Y0, true);
  }
}

void RowScanner::Cell(int c, int r, const CellTri* L, size_t k, RowOut& out) {
  const double X0 = c, X1 = c + 1.0, Y0 = r, Y1 = r + 1.0;
  ++out.st.cells;
  if (!keepPieces_) {
    accA_.assign(k, 0.0);
    accX_.assign(k, 0.0);
    accY_.assign(k, 0.0);
    accN_.assign(k, 0);
  }
  cellDepth_.resize(k);
  for (size_t i = 0; i < k; ++i) {
    slotOf_[static_cast<size_t>(L[i].t)] = static_cast<int32_t>(i);
    const Tri& T = pr_.tris[static_cast<size_t>(L[i].t)];
    cellDepth_[i] = {T.a, T.b, T.c};
  }
  cellPieces_.clear();
  cellHidden_.clear();
  cellPoints_.clear();
  events_.clear();
  for (size_t i = 0; i < k; ++i) {
    const Tri& T = pr_.tris[static_cast<size_t>(L[i].t)];
    for (int j = 0; j < 3; ++j)
      if (T.v[j].x > X0 && T.v[j].x < X1 && T.v[j].y >= Y0 && T.v[j].y <= Y1) events_.push_back(T.v[j].x);
    for (int j = 0; j < 3; ++j) {
      const Edge& e = pr_.edges[static_cast<size_t>(T.e[j])];
      if (e.Horizontal()) continue;
      for (const double Y : {Y0, Y1})
        if (e.Ymin() < Y && Y < e.Ymax()) {
          const double x = e.XAt(Y);
          if (x > X0 && x < X1) events_.push_back(x);
        }
    }
  }

  if (k == 1) {
    // One triangle: its part in the cell, as one convex polygon (lower chain left to right,
    // upper chain back), over its extent in the band.
    const Tri& T = pr_.tris[static_cast<size_t>(L[0].t)];
    const double xa = std::max(X0, L[0].xl), xb = std::min(X1, L[0].xr);
    if (!(xa < xb)) return;
    events_.push_back(xa);
    events_.push_back(xb);
    std::sort(events_.begin(), events_.end());
    lower_.clear();
    upper_.clear();
    for (const double x : events_) {
      if (x < xa || x > xb) continue;
      if (!lower_.empty() && lower_.back().x == x) continue;
      lower_.push_back({x, Lo(T, x, Y0, Y1)});
      upper_.push_back({x, Hi(T, x, Y0, Y1)});
    }
    ++out.st.slabs;
    poly_.assign(lower_.begin(), lower_.end());
    for (size_t i = upper_.size(); i-- > 0;) poly_.push_back(upper_[i]);
    AddPoly(L[0].t, poly_.data(), static_cast<int>(poly_.size()), X0, Y0, false);
  } else {
    ++out.st.sharedCells;
    // Triangles over the whole cell: their lower boundary (convex: the max of lines) is at or
    // below the cell at both sides, so below it all across, and the upper one (concave) above:
    // clamped to the band, their bounds are Y0 and Y1 everywhere, as Lo and Hi would give.
    cover_.assign(k, 0);
    for (size_t i = 0; i < k; ++i) {
      if (!(L[i].xl <= X0 && L[i].xr >= X1)) continue;
      const Tri& T = pr_.tris[static_cast<size_t>(L[i].t)];
      bool below = true, above = true;
      for (int j = 0; j < T.nLo; ++j) {
        const Edge& e = pr_.edges[static_cast<size_t>(T.lo[j])];
        below = below && e.YAt(X0) < Y0 && e.YAt(X1) < Y0;
      }
      for (int j = 0; j < T.nHi; ++j) {
        const Edge& e = pr_.edges[static_cast<size_t>(T.hi[j])];
        above = above && e.YAt(X0) > Y1 && e.YAt(X1) > Y1;
      }
      cover_[i] = below && above;
    }
    // The nearest triangle over the whole cell, when one is: a covering triangle nearer than
    // every other of the cell at the cell's four corners (strictly) is nearer all over it
    // (depth is affine, so the difference is too, and the cell is convex), so the cell is its
    // one piece and no crossing or slab needs finding. Not in a light's view, whose hidden
    // parts are wanted.
    int32_t front = -1;
    if (!recordHidden_ && std::find(cover_.begin(), cover_.end(), 1) != cover_.end()) {
      const Vec2 cn[4] = {{X0, Y0}, {X1, Y0}, {X1, Y1}, {X0, Y1}};
      size_t best = 0;
      double bd = -kInf;
      for (size_t i = 0; i < k; ++i) {
        const std::array<double, 3>& D = cellDepth_[i];
        const double d = D[0] * cn[0].x + D[1] * cn[0].y + D[2];
        if (d > bd) {
          bd = d;
          best = i;
        }
      }
      if (cover_[best]) {
        const std::array<double, 3>& B = cellDepth_[best];
        bool nearest = true;
        for (size_t i = 0; i < k && nearest; ++i) {
          if (i == best) continue;
          const std::array<double, 3>& D = cellDepth_[i];
          for (int q = 0; q < 4 && nearest; ++q)
            nearest = B[0] * cn[q].x + B[1] * cn[q].y + B[2] > D[0] * cn[q].x + D[1] * cn[q].y + D[2];
        }
        if (nearest) {
          front = L[best].t;
          ++out.st.slabs;
          AddPoly(front, cn, 4, X0, Y0, false);
        }
      }
    }
    if (front < 0) {
    // Proper crossings of edges of different triangles inside the cell.
    cellEdges_.clear();
    for (size_t i = 0; i < k; ++i) {
      const Tri& T = pr_.tris[static_cast<size_t>(L[i].t)];
      for (int j = 0; j < 3; ++j) {
        const Edge& e = pr_.edges[static_cast<size_t>(T.e[j])];
        if (e.Vertical() || e.q.x <= X0 || e.p.x >= X1 || e.Ymax() <= Y0 || e.Ymin() >= Y1) continue;
        if (!e.Horizontal()) {
          // The edge's x-range within the band (a saving only: the margin keeps every edge
          // that could meet the cell, rounding included).
          const double ya = std::max(e.Ymin(), Y0), yb = std::min(e.Ymax(), Y1);
          const double xa = e.XAt(ya), xb = e.XAt(yb);
          constexpr double kMargin = 1e-6;
          if (std::max(xa, xb) < X0 - kMargin || std::min(xa, xb) > X1 + kMargin) continue;
        }
        cellEdges_.push_back(T.e[j]);
      }
    }
    std::sort(cellEdges_.begin(), cellEdges_.end());
    cellEdges_.erase(std::unique(cellEdges_.begin(), cellEdges_.end()), cellEdges_.end());
    // A sweep by left end: once an edge starts right of e's right end, so do all after it.
    sweepEdges_.clear();
    for (const int32_t id : cellEdges_) sweepEdges_.push_back({&pr_.edges[static_cast<size_t>(id)], id});
    std::sort(sweepEdges_.begin(), sweepEdges_.end(), [](const SweepEdge& a, const SweepEdge& b) {
      return a.e->p.x < b.e->p.x || (a.e->p.x == b.e->p.x && a.id < b.id);
    });
    for (size_t i = 0; i < sweepEdges_.size(); ++i) {
      const Edge& ei = *sweepEdges_[i].e;
      for (size_t j = i + 1; j < sweepEdges_.size(); ++j) {
        const Edge& fj = *sweepEdges_[j].e;
        if (ei.q.x <= fj.p.x) break;
        if (fj.q.x <= ei.p.x || ei.Ymax() <= fj.Ymin() || fj.Ymax() <= ei.Ymin()) continue;
        // The crossing, from the lower-numbered edge (the same whichever cell asks).
        const bool lower = sweepEdges_[i].id < sweepEdges_[j].id;
        const Edge& e = lower ? ei : fj;
        const Edge& f = lower ? fj : ei;
        if (Same(e.p, f.p) || Same(e.p, f.q) || Same(e.q, f.p) || Same(e.q, f.q)) continue;
        const int o1 = gbuf::Orient2dSign(e.p.x, e.p.y, e.q.x, e.q.y, f.p.x, f.p.y);
        const int o2 = gbuf::Orient2dSign(e.p.x, e.p.y, e.q.x, e.q.y, f.q.x, f.q.y);
        if (o1 * o2 >= 0) continue;
        const int o3 = gbuf::Orient2dSign(f.p.x, f.p.y, f.q.x, f.q.y, e.p.x, e.p.y);
        const int o4 = gbuf::Orient2dSign(f.p.x, f.p.y, f.q.x, f.q.y, e.q.x, e.q.y);
        if (o3 * o4 >= 0) continue;
        const double dx = e.q.x - e.p.x, dy = e.q.y - e.p.y, gx = f.q.x - f.p.x, gy = f.q.y - f.p.y;
        const double den = dx * gy - dy * gx;
        const double t = ((f.p.x - e.p.x) * gy - (f.p.y - e.p.y) * gx) / den;
        const double x = e.p.x + t * dx, y = e.p.y + t * dy;
        if (x > X0 && x < X1 && y > Y0 && y < Y1) {
          events_.push_back(x);
          ++out.st.crossings;
        }
      }
    }
    events_.push_back(X0);
    events_.push_back(X1);
    std::sort(events_.begin(), events_.end());
    events_.erase(std::unique(events_.begin(), events_.end()), events_.end());

    for (size_t s = 0; s + 1 < events_.size(); ++s) {
      const double xa = events_[s], xb = events_[s + 1];
      const double xm = 0.5 * (xa + xb);
      bounds_.clear();
      active_.clear();
      for (size_t i = 0; i < k; ++i) {
        if (cover_[i]) {
          active_.push_back(L[i].t);
          continue;
        }
        if (!(xm > L[i].xl && xm < L[i].xr)) continue;
        const Tri& T = pr_.tris[static_cast<size_t>(L[i].t)];
        const double lm = Lo(T, xm, Y0, Y1), hm = Hi(T, xm, Y0, Y1);
        if (!(hm > lm)) continue;
        bounds_.push_back({Lo(T, xa, Y0, Y1), lm, Lo(T, xb, Y0, Y1), L[i].t, 0});
        bounds_.push_back({Hi(T, xa, Y0, Y1), hm, Hi(T, xb, Y0, Y1), L[i].t, 1});
      }
      if (bounds_.empty() && active_.empty()) continue;
      ++out.st.slabs;
      // The triangles over the whole cell are active from the start, and instead of their
      // bounds (Y0 and Y1 each) two of no triangle (tri −1) stand for the band's floor and
      // ceiling: sorted first among the bounds at Y0 and at Y1 (no lower bound lies at Y1 nor
      // upper at Y0, as a bound pair of zero height is dropped), they leave every span of
      // positive height with the active set it had with the covering triangles' own bounds.
      std::sort(active_.begin(), active_.end());
      bounds_.push_back({Y0, Y0, Y0, -1, 0});
      bounds_.push_back({Y1, Y1, Y1, -1, 1});
      std::sort(bounds_.begin(), bounds_.end(), [](const Bound& a, const Bound& b) {
        if (a.ym != b.ym) return a.ym < b.ym;
        if (a.isHi != b.isHi) return a.isHi > b.isHi;
        return a.tri < b.tri;
      });
      hruns_.clear();
      int32_t runTri = -1;
      size_t runBot = 0, runTop = 0;
      auto flush = [&] {
        if (runTri >= 0) Trap(runTri, xa, xb, bounds_[runBot], bounds_[runTop], X0, Y0, false);
        runTri = -1;
      };
      // Hidden parts: one trapezoid per run of consecutive spans in which a triangle lies under
      // another (closed when it shows, leaves the span set, or a depth split cuts the slab).
      auto closeHidden = [&](int32_t tri) {
        for (size_t h = 0; h < hruns_.size(); ++h)
          if (hruns_[h].tri == tri) {
            Trap(tri, xa, xb, bounds_[hruns_[h].bot], bounds_[hruns_[h].top], X0, Y0, true);
            hruns_[h] = hruns_.back();
            hruns_.pop_back();
            return;
          }
      };
      auto closeAllHidden = [&] {
        for (const HiddenRun& h : hruns_) Trap(h.tri, xa, xb, bounds_[h.bot], bounds_[h.top], X0, Y0, true);
        hruns_.clear();
      };
      for (size_t i = 0; i + 1 < bounds_.size(); ++i) {
        const Bound& b = bounds_[i];
        if (b.tri < 0) {
          // the floor: no change to the active set (the ceiling is the last span's top)
        } else if (b.isHi) {
          active_.erase(std::find(active_.begin(), active_.end(), b.tri));
          if (recordHidden_) closeHidden(b.tri);
        } else {
          active_.insert(std::lower_bound(active_.begin(), active_.end(), b.tri), b.tri);
        }
        if (active_.empty()) {
          flush();
          continue;
        }
        const Bound& top = bounds_[i + 1];
        if (!(top.ym - b.ym > 0) && !(top.ya - b.ya > 0) && !(top.yb - b.yb > 0)) continue;
        int32_t vis = active_[0];
        bool split = false;
        if (active_.size() > 1) {
          // Depth at the span's four corners; the nearest at all four is nearest everywhere.
          const Vec2 cn[4] = {{xa, b.ya}, {xa, top.ya}, {xb, b.yb}, {xb, top.yb}};
          const size_t na = active_.size();
          depthAt_.resize(4 * na);
          int32_t best[4];
          for (int q = 0; q < 4; ++q) {
            double bd = -kInf;
            best[q] = -1;
            for (size_t j = 0; j < na; ++j) {
              const std::array<double, 3>& D = cellDepth_[static_cast<size_t>(slotOf_[static_cast<size_t>(active_[j])])];
              const double d = D[0] * cn[q].x + D[1] * cn[q].y + D[2];
              depthAt_[4 * j + static_cast<size_t>(q)] = d;
              if (d > bd) {
                bd = d;
                best[q] = static_cast<int32_t>(j);
              }
            }
          }
          if (best[0] != best[1] || best[0] != best[2] || best[0] != best[3]) {
            // m dominates j when it is at least as near at every corner (and not exactly
            // coplanar with a lower index than j: ties go to the lower index, as in the cut).
            survivors_.clear();
            for (size_t j = 0; j < na; ++j) {
              bool dominated = false;
              for (size_t m = 0; m < na && !dominated; ++m) {
                if (m == j) continue;
                bool ge = true, eq = true;
                for (int q = 0; q < 4; ++q) {
                  const double dm = depthAt_[4 * m + static_cast<size_t>(q)], dj = depthAt_[4 * j + static_cast<size_t>(q)];
                  ge = ge && dm >= dj;
                  eq = eq && dm == dj;
                }
                dominated = ge && (!eq || active_[m] < active_[j]);
              }
              if (!dominated) survivors_.push_back(static_cast<int32_t>(j));
            }
            if (survivors_.size() == 1) {
              vis = active_[static_cast<size_t>(survivors_[0])];
            } else {
              split = true;
            }
          } else {
            vis = active_[static_cast<size_t>(best[0])];
          }
        }
        if (!split) {
          if (runTri == vis) {
            runTop = i + 1;
          } else {
            flush();
            runTri = vis;
            runBot = i;
            runTop = i + 1;
          }
          if (recordHidden_) {
            closeHidden(vis);
            for (const int32_t h : active_) {
              if (h == vis) continue;
              bool open = false;
              for (HiddenRun& run : hruns_)
                if (run.tri == h) {
                  run.top = i + 1;
                  open = true;
                  break;
                }
              if (!open) hruns_.push_back({h, i, i + 1});
            }
          }
          continue;
        }
        // Interpenetrating triangles: the region of the span where each survivor is nearest.
        flush();
        if (recordHidden_) closeAllHidden();
        ++out.st.splits;
        for (const int32_t sj : survivors_) {
          const Tri& A = pr_.tris[static_cast<size_t>(active_[static_cast<size_t>(sj)])];
          poly_ = {{xa, b.ya}, {xb, b.yb}, {xb, top.yb}, {xa, top.ya}};
          for (const int32_t sm : survivors_) {
            if (sm == sj || poly_.empty()) continue;
            const Tri& B = pr_.tris[static_cast<size_t>(active_[static_cast<size_t>(sm)])];
            const double da = A.a - B.a, db = A.b - B.b, dc = A.c - B.c;
            if (da == 0 && db == 0 && dc == 0) {
              if (active_[static_cast<size_t>(sj)] > active_[static_cast<size_t>(sm)]) poly_.clear();
              continue;
            }
            ClipHalfPlane(poly_, da, db, dc, polyB_);
            poly_.swap(polyB_);
          }
          if (poly_.size() < 3) continue;
          const int32_t a = active_[static_cast<size_t>(sj)];
          const Vec2* pp = poly_.data();
          const int np = static_cast<int>(poly_.size());
          AddPoly(a, pp, np, X0, Y0, false);
          if (recordHidden_)
            for (const int32_t h : active_)
              if (h != a) AddPoly(h, pp, np, X0, Y0, true);
        }
      }
      flush();
      if (recordHidden_) closeAllHidden();
    }
    }
  }

  if (!keepPieces_) {
    // The cell's triangles are in triangle order (row lists are built in it and the column sort
    // is stable), so the fragments are too, as with pieces.
    const bool stream = onPixel_ && *onPixel_;
    std::vector<XsFragment>& dst = stream ? cellFrags_ : out.frags;
    if (stream) cellFrags_.clear();
    int32_t nf = 0;
    for (size_t i = 0; i < k; ++i) {
      if (accN_[i] == 0) continue;
      XsFragment f;
      f.triangle = L[i].t;
      f.firstPiece = static_cast<int64_t>(out.pieces.size());
      f.area = accA_[i];
      f.centroid = {accX_[i] / f.area + X0, accY_[i] / f.area + Y0};
      dst.push_back(f);
      out.st.pieces += accN_[i];
      ++nf;
    }
    out.st.fragments += nf;
    if (stream) {
      if (nf > 0) (*onPixel_)(c, r, cellFrags_.data(), nf);
    } else {
      out.counts[static_cast<size_t>(c)] = nf;
    }
  } else {
    EmitPieces(c, out);
  }
  if (!cellHidden_.empty()) {
    MergeHidden(c, r, L, k);
    Merge(cellHidden_);
  }
  for (const LocalPiece& p : cellHidden_) {
    XsPiece xp;
    xp.first = static_cast<int64_t>(out.points.size());
    xp.count = p.count;
    xp.triangle = p.tri;
    out.points.insert(out.points.end(), cellPoints_.begin() + p.first, cellPoints_.begin() + p.first + p.count);
    out.hidden.push_back(xp);
  }
}

void RowScanner::EmitPieces(int c, RowOut& out) {
  Merge(cellPieces_);
  // Fragments: the cell's pieces grouped by triangle.
  order_.resize(cellPieces_.size());
  std::iota(order_.begin(), order_.end(), 0);
  std::stable_sort(order_.begin(), order_.end(),
                   [&](int32_t a, int32_t b) { return cellPieces_[static_cast<size_t>(a)].tri < cellPieces_[static_cast<size_t>(b)].tri; });
  int32_t nf = 0;
  for (size_t i = 0; i < order_.size();) {
    size_t j = i;
    const int32_t tri = cellPieces_[static_cast<size_t>(order_[i])].tri;
    XsFragment f;
    f.triangle = tri;
    f.firstPiece = static_cast<int64_t>(out.pieces.size());
    double mx = 0, my = 0;
    for (; j < order_.size() && cellPieces_[static_cast<size_t>(order_[j])].tri == tri; ++j) {
      const LocalPiece& p = cellPieces_[static_cast<size_t>(order_[j])];
      XsPiece xp;
      xp.first = static_cast<int64_t>(out.points.size());
      xp.count = p.count;
      xp.triangle = tri;
      out.points.insert(out.points.end(), cellPoints_.begin() + p.first, cellPoints_.begin() + p.first + p.count);
      out.pieces.push_back(xp);
      f.area += p.area;
      mx += p.mx;
      my += p.my;
    }
    f.pieceCount = static_cast<int32_t>(j - i);
    f.centroid = {mx / f.area, my / f.area};
    out.frags.push_back(f);
    ++nf;
    out.st.pieces += f.pieceCount;
    i = j;
  }
  out.st.fragments += nf;
  out.counts[static_cast<size_t>(c)] = nf;
}

void AddStats(XsStats& a, const XsStats& b) {
  a.cells += b.cells;
  a.sharedCells += b.sharedCells;
  a.slabs += b.slabs;
  a.crossings += b.crossings;
  a.splits += b.splits;
  a.pieces += b.pieces;
  a.fragments += b.fragments;
}

// Concatenates rows into a buffer (index fix-ups), rows in order.
CrossScanBuffer Assemble(std::vector<RowOut>& rows, int width, int rowBegin) {
  CrossScanBuffer b;
  b.width = width;
  b.rowBegin = rowBegin;
  b.rows = static_cast<int>(rows.size());
  const size_t nr = rows.size();
  std::vector<int64_t> f0(nr + 1, 0), p0(nr + 1, 0), q0(nr + 1, 0), h0(nr + 1, 0);
  for (size_t r = 0; r < nr; ++r) {
    f0[r + 1] = f0[r] + static_cast<int64_t>(rows[r].frags.size());
    p0[r + 1] = p0[r] + static_cast<int64_t>(rows[r].pieces.size());
    q0[r + 1] = q0[r] + static_cast<int64_t>(rows[r].points.size());
    h0[r + 1] = h0[r] + static_cast<int64_t>(rows[r].hidden.size());
  }
  b.pixelStart.assign(nr * static_cast<size_t>(width) + 1, 0);
  b.fragments.resize(static_cast<size_t>(f0[nr]));
  b.pieces.resize(static_cast<size_t>(p0[nr]));
  b.points.resize(static_cast<size_t>(q0[nr]));
  b.hidden.resize(static_cast<size_t>(h0[nr]));
  tbb::parallel_for(size_t{0}, nr, [&](size_t r) {
    RowOut& o = rows[r];
    int64_t f = f0[r];
    for (int x = 0; x < width; ++x) {
      b.pixelStart[r * static_cast<size_t>(width) + static_cast<size_t>(x)] = f;
      f += o.counts.empty() ? 0 : o.counts[static_cast<size_t>(x)];
    }
    for (size_t i = 0; i < o.frags.size(); ++i) {
      XsFragment fr = o.frags[i];
      fr.firstPiece += p0[r];
      b.fragments[static_cast<size_t>(f0[r]) + i] = fr;
    }
    for (size_t i = 0; i < o.pieces.size(); ++i) {
      XsPiece pc = o.pieces[i];
      pc.first += q0[r];
      b.pieces[static_cast<size_t>(p0[r]) + i] = pc;
    }
    for (size_t i = 0; i < o.hidden.size(); ++i) {
      XsPiece pc = o.hidden[i];
      pc.first += q0[r];
      b.hidden[static_cast<size_t>(h0[r]) + i] = pc;
    }
    std::copy(o.points.begin(), o.points.end(), b.points.begin() + q0[r]);
    std::vector<int32_t>().swap(o.counts);
    std::vector<XsFragment>().swap(o.frags);
    std::vector<XsPiece>().swap(o.pieces);
    std::vector<Vec2>().swap(o.points);
    std::vector<XsPiece>().swap(o.hidden);
  });
  b.pixelStart.back() = f0[nr];
  return b;
}

}  // namespace

double CrossScanBuffer::Coverage(int x, int y) const {
  const size_t i = PixelIndex(x, y);
  double a = 0;
  for (int64_t f = pixelStart[i]; f < pixelStart[i + 1]; ++f) a += fragments[static_cast<size_t>(f)].area;
  return a;
}

CrossScanBuffer CrossScan(const XsScene& scene, const XsOptions& options, XsStats* stats) {
  XsStats st;
  st.triangles = static_cast<int64_t>(scene.triangles.size());
  const Prepared pr = Prepare(scene, st);
  const int W = scene.width, H = scene.height;
  const int R0 = std::clamp(options.rowBegin, 0, H);
  const int R1 = options.rowEnd < 0 ? H : std::clamp(options.rowEnd, R0, H);
  const int nr = R1 - R0;
  // Row lists: each triangle in every row its y-range overlaps (counting sort, stable).
  std::vector<int64_t> rowStart(static_cast<size_t>(nr) + 1, 0);
  auto rowRange = [&](const Tri& T, int& r0, int& r1) {
    r0 = static_cast<int>(std::clamp(std::floor(T.ymin), static_cast<double>(R0), static_cast<double>(R1)));
    r1 = static_cast<int>(std::clamp(std::ceil(T.ymax), static_cast<double>(R0), static_cast<double>(R1))) - 1;
  };
  for (const int32_t t : pr.live) {
    int r0, r1;
    rowRange(pr.tris[static_cast<size_t>(t)], r0, r1);
    for (int r = r0; r <= r1; ++r) ++rowStart[static_cast<size_t>(r - R0) + 1];
  }
  for (int r = 0; r < nr; ++r) rowStart[static_cast<size_t>(r) + 1] += rowStart[static_cast<size_t>(r)];
  std::vector<int32_t> rowTris(static_cast<size_t>(rowStart[static_cast<size_t>(nr)]));
  {
    std::vector<int64_t> fill(rowStart.begin(), rowStart.end() - 1);
    for (const int32_t t : pr.live) {
      int r0, r1;
      rowRange(pr.tris[static_cast<size_t>(t)], r0, r1);
      for (int r = r0; r <= r1; ++r) rowTris[static_cast<size_t>(fill[static_cast<size_t>(r - R0)]++)] = t;
    }
  }
  std::vector<RowOut> rows(static_cast<size_t>(nr));
  tbb::enumerable_thread_specific<RowScanner> scanners([&] { return RowScanner(pr, W, options); });
  tbb::parallel_for(tbb::blocked_range<int>(0, nr, 1), [&](const tbb::blocked_range<int>& range) {
    RowScanner& sc = scanners.local();
    for (int i = range.begin(); i != range.end(); ++i) {
      const int64_t b = rowStart[static_cast<size_t>(i)], e = rowStart[static_cast<size_t>(i) + 1];
      RowOut& o = rows[static_cast<size_t>(i)];
      o.counts.assign(static_cast<size_t>(W), 0);
      if (b < e) sc.Row(R0 + i, rowTris.data() + b, static_cast<size_t>(e - b), o);
    }
  });
  for (const RowOut& o : rows) AddStats(st, o.st);
  CrossScanBuffer buf = Assemble(rows, W, R0);
  if (stats) *stats = st;
  return buf;
}

// ---- polygon helpers ----

double PolygonArea(const Vec2* p, int n) {
  if (n < 3) return 0;
  double s = 0;
  const Vec2 o = p[0];
  for (int i = 1; i + 1 < n; ++i)
    s += (p[i].x - o.x) * (p[i + 1].y - o.y) - (p[i + 1].x - o.x) * (p[i].y - o.y);
  return 0.5 * s;
}

void PolygonMoments(const Vec2* p, int n, double& area, double& mx, double& my) {
  area = mx = my = 0;
  if (n < 3) return;
  const Vec2 o = p[0];
  double a2 = 0, sx = 0, sy = 0;
  for (int i = 1; i + 1 < n; ++i) {
    const double x1 = p[i].x - o.x, y1 = p[i].y - o.y, x2 = p[i + 1].x - o.x, y2 = p[i + 1].y - o.y;
    const double cr = x1 * y2 - x2 * y1;  // twice the signed area of the fan triangle (o, i, i+1)
    a2 += cr;
    sx += cr * (x1 + x2);
    sy += cr * (y1 + y2);
  }
  area = 0.5 * a2;
  mx = sx / 6.0 + o.x * area;
  my = sy / 6.0 + o.y * area;
}

void PolygonBilinearMoments(const Vec2* p, int n, Vec2 o, double m[4]) {
  m[0] = m[1] = m[2] = m[3] = 0;
  if (n < 3) return;
  double a = 0, sx = 0, sy = 0, sxy = 0;
  for (int i = 0; i < n; ++i) {
    const Vec2& P = p[i];
    const Vec2& Q = p[(i + 1) % n];
    const double x1 = P.x - o.x, y1 = P.y - o.y, x2 = Q.x - o.x, y2 = Q.y - o.y;
    const double cr = x1 * y2 - x2 * y1;
    a += cr;
    sx += cr * (x1 + x2);
    sy += cr * (y1 + y2);
    sxy += cr * (x1 * y2 + 2 * x1 * y1 + 2 * x2 * y2 + x2 * y1);
  }
  m[0] = a / 2;
  m[1] = sx / 6;
  m[2] = sy / 6;
  m[3] = sxy / 24;
}

void ClipHalfPlane(const std::vector<Vec2>& in, double a, double b, double c, std::vector<Vec2>& out) {
  out.clear();
  const size_t n = in.size();
  if (n == 0) return;
  for (size_t i = 0; i < n; ++i) {
    const Vec2& P = in[i];
    const Vec2& Q = in[(i + 1) % n];
    const double vp = a * P.x + b * P.y + c, vq = a * Q.x + b * Q.y + c;
    if (vp >= 0) out.push_back(P);
    if ((vp >= 0) != (vq >= 0) && vp != vq) {
      const double t = vp / (vp - vq);
      // Interpolate from the end on the kept side (either would do; this one is exact at t = 0).
      out.push_back({P.x + t * (Q.x - P.x), P.y + t * (Q.y - P.y)});
    }
  }
  if (out.size() < 3) out.clear();
}

void ConvexHull(const Vec2* p, int n, std::vector<Vec2>& out) {
  std::vector<Vec2> pts(p, p + n);
  std::sort(pts.begin(), pts.end(), Less);
  pts.erase(std::unique(pts.begin(), pts.end(), Same), pts.end());
  out.clear();
  if (pts.size() < 3) return;
  out.resize(2 * pts.size());
  size_t k = 0;
  auto turn = [](const Vec2& a, const Vec2& b, const Vec2& c) { return gbuf::Orient2dSign(a.x, a.y, b.x, b.y, c.x, c.y); };
  for (size_t i = 0; i < pts.size(); ++i) {  // lower hull
    while (k >= 2 && turn(out[k - 2], out[k - 1], pts[i]) <= 0) --k;
    out[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {  // upper hull
    while (k >= t && turn(out[k - 2], out[k - 1], pts[i]) <= 0) --k;
    out[k++] = pts[i];
  }
  out.resize(k - 1);
  if (out.size() < 3) out.clear();
}

void IntersectConvex(const Vec2* a, int na, const Vec2* b, int nb, std::vector<Vec2>& out, std::vector<Vec2>& scratch) {
  out.assign(a, a + na);
  const double sb = PolygonArea(b, nb);
  if (!(std::fabs(sb) > 0) || na < 3) {
    out.clear();
    return;
  }
  const double sign = sb > 0 ? 1.0 : -1.0;
  for (int i = 0; i < nb && !out.empty(); ++i) {
    const Vec2& P = b[i];
    const Vec2& Q = b[(i + 1) % nb];
    if (Same(P, Q)) continue;
    // Left of P→Q (for a counter-clockwise b): −(Q−P)⊥ · (x − P) ≥ 0.
    const double ea = -(Q.y - P.y) * sign, eb = (Q.x - P.x) * sign;
    ClipHalfPlane(out, ea, eb, -(ea * P.x + eb * P.y), scratch);
    out.swap(scratch);
  }
  if (out.size() >= 3 && PolygonArea(out.data(), static_cast<int>(out.size())) < 0) std::reverse(out.begin(), out.end());
}

void SplitToCells(const Vec2* p, int n, std::vector<CellPart>& parts, std::vector<Vec2>& points, std::vector<Vec2>& s1,
                  std::vector<Vec2>& s2) {
  if (n < 3) return;
  double x0 = kInf, x1 = -kInf, y0 = kInf, y1 = -kInf;
  for (int i = 0; i < n; ++i) {
    x0 = std::min(x0, p[i].x);
    x1 = std::max(x1, p[i].x);
    y0 = std::min(y0, p[i].y);
    y1 = std::max(y1, p[i].y);
  }
  if (!(x1 > x0) || !(y1 > y0)) return;
  const int64_t c0 = static_cast<int64_t>(std::floor(x0)), c1 = static_cast<int64_t>(std::ceil(x1)) - 1;
  const int64_t r0 = static_cast<int64_t>(std::floor(y0)), r1 = static_cast<int64_t>(std::ceil(y1)) - 1;
  std::vector<Vec2> strip, cell;
  for (int64_t c = c0; c <= c1; ++c) {
    s1.assign(p, p + n);
    if (c > c0) {
      ClipHalfPlane(s1, 1, 0, -static_cast<double>(c), s2);
      s1.swap(s2);
    }
    if (c < c1) {
      ClipHalfPlane(s1, -1, 0, static_cast<double>(c + 1), s2);
      s1.swap(s2);
    }
    if (s1.size() < 3) continue;
    strip = s1;
    double sy0 = kInf, sy1 = -kInf;
    for (const Vec2& q : strip) {
      sy0 = std::min(sy0, q.y);
      sy1 = std::max(sy1, q.y);
    }
    const int64_t a0 = std::max(r0, static_cast<int64_t>(std::floor(sy0)));
    const int64_t a1 = std::min(r1, static_cast<int64_t>(std::ceil(sy1)) - 1);
    for (int64_t r = a0; r <= a1; ++r) {
      cell = strip;
      if (r > a0) {
        ClipHalfPlane(cell, 0, 1, -static_cast<double>(r), s2);
        cell.swap(s2);
      }
      if (r < a1) {
        ClipHalfPlane(cell, 0, -1, static_cast<double>(r + 1), s2);
        cell.swap(s2);
      }
      if (cell.size() < 3 || !(PolygonArea(cell.data(), static_cast<int>(cell.size())) > 0)) continue;
      CellPart cp;
      cp.ix = c;
      cp.iy = r;
      cp.first = static_cast<int32_t>(points.size());
      cp.count = static_cast<int32_t>(cell.size());
      points.insert(points.end(), cell.begin(), cell.end());
      parts.push_back(cp);
    }
  }
}

CrossScanBuffer Resample(const CrossScanBuffer& src, double scale, Vec2 origin, int width, int height) {
  CrossScanBuffer b;
  b.width = std::max(0, width);
  b.rowBegin = 0;
  b.rows = std::max(0, height);
  b.pixelStart.assign(static_cast<size_t>(b.width) * b.rows + 1, 0);
  if (!(scale > 0) || !std::isfinite(scale) || b.width == 0 || b.rows == 0) return b;
  struct Rec {
    int64_t pixel;
    int32_t tri;
    int64_t order;
    int32_t first, count;
  };
  std::vector<Rec> recs;
  std::vector<Vec2> pts, poly, s1, s2;
  std::vector<CellPart> parts;
  int64_t order = 0;
  for (const XsFragment& f : src.fragments)
    for (int64_t k = 0; k < f.pieceCount; ++k) {
      const XsPiece& pc = src.pieces[static_cast<size_t>(f.firstPiece + k)];
      poly.resize(static_cast<size_t>(pc.count));
      for (int i = 0; i < pc.count; ++i) {
        const Vec2& q = src.points[static_cast<size_t>(pc.first + i)];
        poly[static_cast<size_t>(i)] = {(q.x - origin.x) * scale, (q.y - origin.y) * scale};
      }
      parts.clear();
      SplitToCells(poly.data(), pc.count, parts, pts, s1, s2);
      for (const CellPart& cp : parts) {
        if (cp.ix < 0 || cp.iy < 0 || cp.ix >= b.width || cp.iy >= b.rows) continue;
        recs.push_back({cp.iy * b.width + cp.ix, f.triangle, order++, cp.first, cp.count});
      }
    }
  std::sort(recs.begin(), recs.end(), [](const Rec& a, const Rec& c) {
    if (a.pixel != c.pixel) return a.pixel < c.pixel;
    if (a.tri != c.tri) return a.tri < c.tri;
    return a.order < c.order;
  });
  std::vector<int64_t> counts(static_cast<size_t>(b.width) * b.rows, 0);
  for (size_t i = 0; i < recs.size();) {
    size_t j = i;
    XsFragment f;
    f.triangle = recs[i].tri;
    f.firstPiece = static_cast<int64_t>(b.pieces.size());
    double mx = 0, my = 0;
    for (; j < recs.size() && recs[j].pixel == recs[i].pixel && recs[j].tri == recs[i].tri; ++j) {
      XsPiece pc;
      pc.first = static_cast<int64_t>(b.points.size());
      pc.count = recs[j].count;
      pc.triangle = f.triangle;
      b.points.insert(b.points.end(), pts.begin() + recs[j].first, pts.begin() + recs[j].first + recs[j].count);
      double a, x, y;
      PolygonMoments(b.points.data() + pc.first, pc.count, a, x, y);
      f.area += a;
      mx += x;
      my += y;
      b.pieces.push_back(pc);
    }
    f.pieceCount = static_cast<int32_t>(j - i);
    f.centroid = {mx / f.area, my / f.area};
    b.fragments.push_back(f);
    ++counts[static_cast<size_t>(recs[i].pixel)];
    i = j;
  }
  for (size_t p = 0; p < counts.size(); ++p) b.pixelStart[p + 1] = b.pixelStart[p] + counts[p];
  return b;
}

}  // namespace render
