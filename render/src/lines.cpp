#include "render/lines.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gbuf/large_alloc.h"

namespace render {

using Eigen::Vector2f;

namespace {

// 8-neighbour offsets in cyclic order starting north (P2 .. P9 of Zhang and Suen), y up.
constexpr int kDx[8] = {0, 1, 1, 1, 0, -1, -1, -1};
constexpr int kDy[8] = {1, 1, 0, -1, -1, -1, 0, 1};

// The kind a pixel is drawn as: profile before boundary before crease.
int PixelKind(uint8_t bits, uint8_t kinds) {
  for (LineKind k : {LineKind::kProfile, LineKind::kBoundary, LineKind::kCrease})
    if (bits & kinds & Bit(k)) return static_cast<int>(k);
  return -1;
}

std::vector<Vector2f> Simplify(const std::vector<Vector2f>& p, double tol) {
  if (p.size() < 3) return p;
  std::vector<uint8_t> keep(p.size(), 0);
  keep.front() = keep.back() = 1;
  std::vector<std::pair<size_t, size_t>> stack{{0, p.size() - 1}};
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b <= a + 1) continue;
    const Vector2f d = p[b] - p[a];
    const float len = d.norm();
    float best = -1;
    size_t at = a;
    for (size_t k = a + 1; k < b; ++k) {
      const Vector2f r = p[k] - p[a];
      const float dist = len > 0 ? std::fabs(d.x() * r.y() - d.y() * r.x()) / len : r.norm();
      if (dist > best) best = dist, at = k;
    }
    if (best > tol) {
      keep[at] = 1;
      stack.push_back({a, at});
      stack.push_back({at, b});
    }
  }
  std::vector<Vector2f> out;
  for (size_t k = 0; k < p.size(); ++k)
    if (keep[k]) out.push_back(p[k]);
  return out;
}

void Smooth(std::vector<Vector2f>& p, bool closed) {
  const size_t n = p.size();
  if (n < 3) return;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Vector2f> q = p;
    for (size_t k = 0; k < n; ++k) {
      if (!closed && (k == 0 || k + 1 == n)) continue;
      const Vector2f& a = p[(k + n - 1) % n];
      const Vector2f& b = p[(k + 1) % n];
      q[k] = 0.25f * a + 0.5f * p[k] + 0.25f * b;
    }
    p.swap(q);
  }
}

}  // namespace

namespace {

// The thinned line pixels in one byte each: bits 0–2 the kind's tag (1 + kind, 0: none), bits 3–6
// the number of 8-neighbours of the same kind (set by Degrees), bit 7 "traced".
constexpr uint8_t kTagMask = 7, kSeen = 0x80;

struct TagPlane {
  gbuf::Raster<uint8_t> tag;
  std::vector<int64_t> pix[3];  // per kind (profile, boundary, crease order of PixelKind), pixel indices
  int nx = 0, ny = 0;
  bool On(int i, int j, uint8_t t) const {
    return i >= 0 && j >= 0 && i < nx && j < ny && (tag.values()[static_cast<size_t>(j) * nx + i] & kTagMask) == t;
  }
};

int Slot(LineKind k) { return k == LineKind::kProfile ? 0 : k == LineKind::kBoundary ? 1 : 2; }

// Zhang–Suen thinning of one kind's pixels, iterating over its remaining candidates only.
void ThinKind(TagPlane& tp, LineKind kind) {
  const uint8_t t = static_cast<uint8_t>(1 + static_cast<int>(kind));
  std::vector<int64_t>& cand = tp.pix[Slot(kind)];
  uint8_t* tag = tp.tag.values().data();
  std::vector<int64_t> del;
  for (int it = 0; it < 64; ++it) {
    bool changed = false;
    for (int step = 0; step < 2; ++step) {
      del.clear();
      for (int64_t k : cand) {
        if ((tag[k] & kTagMask) != t) continue;
        const int i = static_cast<int>(k % tp.nx), j = static_cast<int>(k / tp.nx);
        int p[8], b = 0, a = 0;
        for (int d = 0; d < 8; ++d) b += p[d] = tp.On(i + kDx[d], j + kDy[d], t);
        for (int d = 0; d < 8; ++d) a += !p[d] && p[(d + 1) & 7];
        if (b < 2 || b > 6 || a != 1) continue;
        // p[0] = N (P2), p[2] = E (P4), p[4] = S (P6), p[6] = W (P8).
        if (step == 0 ? (p[0] && p[2] && p[4]) || (p[2] && p[4] && p[6])
                      : (p[0] && p[2] && p[6]) || (p[0] && p[4] && p[6]))
          continue;
        del.push_back(k);
      }
      for (int64_t k : del) tag[k] = 0;
      changed |= !del.empty();
    }
    if (!changed) break;
    cand.erase(std::remove_if(cand.begin(), cand.end(), [&](int64_t k) { return (tag[k] & kTagMask) != t; }), cand.end());
  }
  // Zhang–Suen leaves staircase corners (a pixel whose neighbours touch each other anyway): drop a
  // pixel of two or three neighbours that form one 8-connected group without it, so every curve
  // pixel has exactly two neighbours and the tracer sees no false junctions.
  for (int pass = 0; pass < 4; ++pass) {
    bool changed = false;
    for (int64_t k : cand) {
      if ((tag[k] & kTagMask) != t) continue;
      const int i = static_cast<int>(k % tp.nx), j = static_cast<int>(k / tp.nx);
      int p[8], b = 0;
      for (int d = 0; d < 8; ++d) b += p[d] = tp.On(i + kDx[d], j + kDy[d], t);
      if (b < 2 || b > 3) continue;
      // Groups around the ring: runs of set neighbours, joined across an unset diagonal whose two
      // side neighbours are set (they touch).
      int runs = 0, joins = 0;
      for (int d = 0; d < 8; ++d) runs += p[d] && !p[(d + 7) & 7];
      for (int d = 1; d < 8; d += 2) joins += !p[d] && p[d - 1] && p[(d + 1) & 7];
      if (runs - joins != 1) continue;
      tag[k] = 0;
      changed = true;
    }
    if (!changed) break;
  }
}

TagPlane Thinned(const gbuf::Raster<uint8_t>& lines, uint8_t kinds) {
  const gbuf::Grid& g = lines.grid();
  TagPlane tp;
  tp.nx = g.nx;
  tp.ny = g.ny;
  tp.tag = gbuf::Raster<uint8_t>(g, 0);
  const uint8_t* in = lines.values().data();
  uint8_t* tag = tp.tag.values().data();
  const uint8_t want = kinds & (Bit(LineKind::kProfile) | Bit(LineKind::kBoundary) | Bit(LineKind::kCrease));
  for (int64_t k = 0; k < g.size(); ++k) {
    if (!(in[k] & want)) continue;
    const int kind = PixelKind(in[k], kinds);
    tag[k] = static_cast<uint8_t>(1 + kind);
    tp.pix[Slot(static_cast<LineKind>(kind))].push_back(k);
  }
  for (LineKind kind : {LineKind::kProfile, LineKind::kBoundary, LineKind::kCrease}) ThinKind(tp, kind);
  return tp;
}

}  // namespace

gbuf::Raster<uint8_t> ThinLinePixels(const gbuf::Raster<uint8_t>& lines, uint8_t kinds) {
  TagPlane tp = Thinned(lines, kinds);
  return std::move(tp.tag);
}

std::vector<Polyline> ChainLinePixels(const gbuf::Raster<uint8_t>& lines, uint8_t kinds, double simplifyPx,
                                      double minLengthPx) {
  TagPlane tp = Thinned(lines, kinds);
  uint8_t* tagv = tp.tag.values().data();
  const int nx = tp.nx;
  auto at = [&](int i, int j) -> uint8_t& { return tagv[static_cast<size_t>(j) * nx + i]; };
  std::vector<Polyline> out;
  for (LineKind kind : {LineKind::kProfile, LineKind::kBoundary, LineKind::kCrease}) {
    const uint8_t t = static_cast<uint8_t>(1 + static_cast<int>(kind));
    auto on = [&](int i, int j) { return tp.On(i, j, t); };
    auto deg = [&](int i, int j) { return (at(i, j) >> 3) & 15; };
    auto seen = [&](int i, int j) { return (at(i, j) & kSeen) != 0; };
    auto mark = [&](int i, int j) { at(i, j) |= kSeen; };
    std::vector<int64_t>& pix = tp.pix[Slot(kind)];
    pix.erase(std::remove_if(pix.begin(), pix.end(), [&](int64_t k) { return (tagv[k] & kTagMask) != t; }), pix.end());
    if (pix.empty()) continue;
    for (int64_t k : pix) {
      const int i = static_cast<int>(k % nx), j = static_cast<int>(k / nx);
      int n = 0;
      for (int d = 0; d < 8; ++d) n += on(i + kDx[d], j + kDy[d]);
      at(i, j) = static_cast<uint8_t>(t | n << 3);
    }
    // Walks from (i, j) (already in the chain) through untraced pixels, 4-neighbours first,
    // until a dead end or a junction (which ends the chain and stays available to its other
    // branches).
    auto walk = [&](int i, int j, std::vector<Eigen::Vector2i>& chain) {
      while (true) {
        int ni = -1, nj = -1;
        for (int pass = 0; pass < 2 && ni < 0; ++pass)
          for (int d = pass; d < 8; d += 2) {  // pass 0: N, E, S, W; pass 1: the diagonals
            const int a = i + kDx[d], b = j + kDy[d];
            if (on(a, b) && !seen(a, b)) {
              ni = a, nj = b;
              break;
            }
          }
        if (ni < 0) {
          // A dead end next to a junction already traced: end the chain on it.
          for (int d = 0; d < 8; ++d) {
            const int a = i + kDx[d], b = j + kDy[d];
            if (on(a, b) && deg(a, b) >= 3 && chain.size() >= 2 && !(chain[chain.size() - 2] == Eigen::Vector2i(a, b))) {
              chain.emplace_back(a, b);
              break;
            }
          }
          return;
        }
        chain.emplace_back(ni, nj);
        if (deg(ni, nj) >= 3) return;
        mark(ni, nj);
        i = ni, j = nj;
      }
    };
    auto emit = [&](std::vector<Eigen::Vector2i>& chain, bool closed) {
      if (chain.size() < 2) return;
      if (!closed) {
        double len = 0;
        for (size_t k = 1; k < chain.size(); ++k) len += (chain[k] - chain[k - 1]).cast<double>().norm();
        if (len < minLengthPx) return;
      }
      Polyline pl;
      pl.kind = kind;
      pl.closed = closed;
      for (const auto& c : chain) pl.pts.emplace_back(c.x() + 0.5f, c.y() + 0.5f);
      Smooth(pl.pts, closed);
      if (!closed) pl.pts = Simplify(pl.pts, simplifyPx);
      else if (pl.pts.size() > 4) {
        // A loop: simplify as two halves so both ends stay.
        const size_t h = pl.pts.size() / 2;
        std::vector<Vector2f> a(pl.pts.begin(), pl.pts.begin() + static_cast<std::ptrdiff_t>(h + 1)),
            b(pl.pts.begin() + static_cast<std::ptrdiff_t>(h), pl.pts.end());
        b.push_back(pl.pts.front());
        a = Simplify(a, simplifyPx);
        b = Simplify(b, simplifyPx);
        a.pop_back();
        a.insert(a.end(), b.begin(), b.end() - 1);
        pl.pts = std::move(a);
      }
      out.push_back(std::move(pl));
    };
    // End points first, then the branches of junctions, then what is left (loops).
    std::vector<Eigen::Vector2i> chain;
    for (int pass = 0; pass < 3; ++pass)
      for (int64_t k : pix) {
        const int i = static_cast<int>(k % nx), j = static_cast<int>(k / nx);
        const int d0 = deg(i, j);
        if (pass == 0 && !(d0 == 1 && !seen(i, j))) continue;
        if (pass == 1 && d0 < 3) continue;
        if (pass == 2 && seen(i, j)) continue;
        if (pass == 1) {
          mark(i, j);
          for (int d = 0; d < 8; ++d) {
            const int a = i + kDx[d], b = j + kDy[d];
            if (!on(a, b) || seen(a, b)) continue;
            chain.assign({{i, j}, {a, b}});
            if (deg(a, b) < 3) {
              mark(a, b);
              walk(a, b, chain);
            }
            emit(chain, false);
          }
          continue;
        }
        mark(i, j);
        chain.assign({{i, j}});
        walk(i, j, chain);
        bool closed = false;
        if (pass == 2 && chain.size() >= 3) {
          const Eigen::Vector2i d = chain.back() - chain.front();
          closed = std::abs(d.x()) <= 1 && std::abs(d.y()) <= 1;
        }
        emit(chain, closed);
      }
  }
  return out;
}

std::vector<Polyline> ProjectPaths(const ViewBuffer& vb, const std::vector<PathPolyline>& paths, double tolPx) {
  std::vector<Polyline> out;
  const gbuf::Grid& g = vb.view.grid;
  const gbuf::ViewRays& rays = vb.view.rays;
  struct Sample {
    Vector2f p;
    bool visible;
    bool valid;
  };
  auto project = [&](const Eigen::Vector3d& w) {
    const Eigen::Vector3d v = rays.ToView(w);
    Sample s{Vector2f::Zero(), true, true};
    double u = v.x(), t = v.y();
    if (rays.perspective) {
      if (!(v.z() < -rays.nearMm)) {
        s.valid = false;
        return s;
      }
      u /= -v.z();
      t /= -v.z();
    }
    const double fx = (u - g.x0) / g.h, fy = (t - g.y0) / g.h;
    s.p = Vector2f(static_cast<float>(fx), static_cast<float>(fy));
    const int i = static_cast<int>(std::floor(fx)), j = static_cast<int>(std::floor(fy));
    if (g.contains(i, j) && vb.hit(i, j)) s.visible = v.z() >= vb.gb.depth.at(i, j) - tolPx * vb.FootprintMm(i, j);
    return s;
  };
  auto kindOf = [](PathKind k) {
    return k == PathKind::kCut ? LineKind::kPathCut : k == PathKind::kRapid ? LineKind::kPathRapid : LineKind::kPathPlunge;
  };
  for (const PathPolyline& pp : paths) {
    Polyline run;
    run.kind = kindOf(pp.kind);
    auto flush = [&] {
      if (run.pts.size() >= 2) {
        run.pts = Simplify(run.pts, 0.2);
        out.push_back(run);
      }
      run.pts.clear();
    };
    for (size_t k = 0; k + 1 < pp.pts.size(); ++k) {
      const Sample a = project(pp.pts[k]), b = project(pp.pts[k + 1]);
      if (!a.valid || !b.valid) {
        flush();
        continue;
      }
      const int n = std::clamp(static_cast<int>(std::ceil((b.p - a.p).norm() / 0.5f)), 1, 100000);
      for (int s = (k == 0 || run.pts.empty()) ? 0 : 1; s <= n; ++s) {
        const Sample c = project(pp.pts[k] + (pp.pts[k + 1] - pp.pts[k]) * (static_cast<double>(s) / n));
        if (!c.valid) continue;
        const bool hidden = !c.visible;
        if (!run.pts.empty() && hidden != run.hidden) {
          const Vector2f last = run.pts.back();
          flush();
          run.pts.push_back(last);  // the runs meet
        }
        run.hidden = hidden;
        run.pts.push_back(c.p);
      }
    }
    flush();
  }
  return out;
}

LineStyles LineStyles::Default() {
  LineStyles s;
  s.at(LineKind::kProfile) = {2.2, {20, 22, 28}, 1, 0};
  s.at(LineKind::kCrease) = {1.3, {45, 50, 62}, 1, 0};
  s.at(LineKind::kBoundary) = {1.0, {70, 80, 110}, 1, 0};
  s.at(LineKind::kContour) = {0.8, {150, 95, 40}, 0.9, 0};
  s.at(LineKind::kHatch) = {0.6, {60, 64, 76}, 0.75, 0};
  s.at(LineKind::kPathCut) = {0.9, {0, 110, 200}, 0.95, 0};
  s.at(LineKind::kPathRapid) = {1.0, {215, 40, 40}, 0.95, 5};
  s.at(LineKind::kPathPlunge) = {1.3, {235, 140, 0}, 1, 0};
  return s;
}

namespace {

// Draw order: hatch under contour under crease under boundary under profile, paths on top.
constexpr LineKind kOrder[kLineKinds] = {LineKind::kHatch,     LineKind::kContour,  LineKind::kCrease,
                                         LineKind::kBoundary,  LineKind::kProfile,  LineKind::kPathCut,
                                         LineKind::kPathPlunge, LineKind::kPathRapid};

double DashOf(const LineStyle& st, bool hidden) { return st.dashPx > 0 ? st.dashPx : hidden ? 3.0 : 0.0; }

}  // namespace

void DrawPolylines(gbuf::Raster<gbuf::Rgb8>& img, const std::vector<Polyline>& lines, const LineStyles& styles) {
  const gbuf::Grid& g = img.grid();
  if (g.empty()) return;
  gbuf::LargeVector<float> cov(static_cast<size_t>(g.size()), 0.0f);
  for (LineKind kind : kOrder)
    for (int hiddenPass = 1; hiddenPass >= 0; --hiddenPass) {
      const bool hidden = hiddenPass == 1;
      const LineStyle& st = styles.at(kind);
      int bx0 = g.nx, by0 = g.ny, bx1 = -1, by1 = -1;
      for (const Polyline& pl : lines) {
        if (pl.kind != kind || pl.hidden != hidden || pl.pts.size() < 2) continue;
        const float r = static_cast<float>(0.5 * st.widthPx * pl.widthScale);
        const double dash = DashOf(st, hidden);
        const size_t n = pl.pts.size(), segs = pl.closed ? n : n - 1;
        double along = 0;
        for (size_t s = 0; s < segs; ++s) {
          const Vector2f a = pl.pts[s], b = pl.pts[(s + 1) % n];
          const Vector2f d = b - a;
          const float len2 = d.squaredNorm(), len = std::sqrt(len2);
          const int i0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r - 1)));
          const int i1 = std::min(g.nx - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r + 1)));
          const int j0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r - 1)));
          const int j1 = std::min(g.ny - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r + 1)));
          if (i0 > i1 || j0 > j1) {
            along += len;
            continue;
          }
          bx0 = std::min(bx0, i0), bx1 = std::max(bx1, i1), by0 = std::min(by0, j0), by1 = std::max(by1, j1);
          for (int j = j0; j <= j1; ++j)
            for (int i = i0; i <= i1; ++i) {
              const Vector2f c(i + 0.5f, j + 0.5f);
              float t = len2 > 0 ? (c - a).dot(d) / len2 : 0;
              t = std::clamp(t, 0.0f, 1.0f);
              const float dist = (a + t * d - c).norm();
              float v = std::clamp(r + 0.5f - dist, 0.0f, 1.0f);
              if (v <= 0) continue;
              if (dash > 0 && std::fmod(along + t * len, 2 * dash) >= dash) continue;
              float& cv = cov[static_cast<size_t>(g.index(i, j))];
              cv = std::max(cv, v);
            }
          along += len;
        }
      }
      if (bx1 < 0) continue;
      const float op = static_cast<float>(st.opacity * (hidden ? styles.hiddenOpacity : 1));
      for (int j = by0; j <= by1; ++j)
        for (int i = bx0; i <= bx1; ++i) {
          float& cv = cov[static_cast<size_t>(g.index(i, j))];
          if (cv <= 0) continue;
          const float a = cv * op;
          gbuf::Rgb8& p = img.at(i, j);
          for (int c = 0; c < 3; ++c)
            p[static_cast<size_t>(c)] = static_cast<uint8_t>(std::lround(p[static_cast<size_t>(c)] * (1 - a) + st.color[static_cast<size_t>(c)] * a));
          cv = 0;
        }
    }
}

std::string Svg(int width, int height, const std::vector<Polyline>& lines, const LineStyles& styles,
                gbuf::Rgb8 background, const std::string& title) {
  std::string s;
  char buf[256];
  auto hex = [](gbuf::Rgb8 c) {
    char h[8];
    std::snprintf(h, sizeof h, "#%02x%02x%02x", c[0], c[1], c[2]);
    return std::string(h);
  };
  auto esc = [](const std::string& t) {
    std::string o;
    for (char c : t) {
      if (c == '<') o += "&lt;";
      else if (c == '>') o += "&gt;";
      else if (c == '&') o += "&amp;";
      else o += c;
    }
    return o;
  };
  std::snprintf(buf, sizeof buf,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n", width,
                height, width, height);
  s += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  s += buf;
  s += "<title>" + esc(title) + "</title>\n";
  s += "<rect width=\"100%\" height=\"100%\" fill=\"" + hex(background) + "\"/>\n";
  for (LineKind kind : kOrder)
    for (int hiddenPass = 1; hiddenPass >= 0; --hiddenPass) {
      const bool hidden = hiddenPass == 1;
      const LineStyle& st = styles.at(kind);
      bool open = false;
      for (const Polyline& pl : lines) {
        if (pl.kind != kind || pl.hidden != hidden || pl.pts.size() < 2) continue;
        if (!open) {
          const double dash = DashOf(st, hidden);
          std::snprintf(buf, sizeof buf,
                        "<g id=\"%s%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"%.2f\" stroke-opacity=\"%.3f\" "
                        "stroke-linecap=\"round\" stroke-linejoin=\"round\"",
                        LineKindName(kind), hidden ? "-hidden" : "", hex(st.color).c_str(), st.widthPx,
                        st.opacity * (hidden ? styles.hiddenOpacity : 1));
          s += buf;
          if (dash > 0) {
            std::snprintf(buf, sizeof buf, " stroke-dasharray=\"%.2f %.2f\"", dash, dash);
            s += buf;
          }
          s += ">\n";
          open = true;
        }
        s += pl.closed ? "<polygon" : "<polyline";
        if (pl.widthScale != 1) {
          std::snprintf(buf, sizeof buf, " stroke-width=\"%.2f\"", st.widthPx * pl.widthScale);
          s += buf;
        }
        s += " points=\"";
        for (size_t k = 0; k < pl.pts.size(); ++k) {
          std::snprintf(buf, sizeof buf, "%s%.2f,%.2f", k ? " " : "", pl.pts[k].x(), height - pl.pts[k].y());
          s += buf;
        }
        s += "\"/>\n";
      }
      if (open) s += "</g>\n";
    }
  s += "</svg>\n";
  return s;
}

}  // namespace render
