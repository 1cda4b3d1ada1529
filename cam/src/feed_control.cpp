#include "cam/feed_control.h"

#include <algorithm>
#include <cmath>

#include "gbuf/base/number_format.h"

namespace cam {

using toolpath::Arc;
using toolpath::EndOf;
using toolpath::Feed;
using toolpath::Move;
using toolpath::Point3;
using toolpath::Toolpath;

using gbuf::ErrorCode;
using gbuf::Status;

Toolpath SplitFeeds(const Toolpath& tp, double pieceMm, std::vector<int64_t>* origin) {
  Toolpath out(tp.start());
  if (origin) origin->clear();
  Point3 cur = tp.start();
  for (size_t k = 0; k < tp.size(); ++k) {
    const Move& m = tp.moves()[k];
    const auto* f = std::get_if<Feed>(&m);
    const double L = f ? Distance(cur, f->to) : 0;
    if (f && pieceMm > 0 && L > pieceMm) {
      const int n = static_cast<int>(std::min(std::ceil(L / pieceMm), 1e6));
      for (int i = 1; i <= n; ++i) {
        const double t = static_cast<double>(i) / n;
        Feed p = *f;
        if (i < n) p.to = {cur.x + t * (f->to.x - cur.x), cur.y + t * (f->to.y - cur.y), cur.z + t * (f->to.z - cur.z)};
        out.Add(p, tp.line(k));
        if (origin) origin->push_back(static_cast<int64_t>(k));
      }
    } else {
      out.Add(m, tp.line(k));
      if (origin) origin->push_back(static_cast<int64_t>(k));
    }
    cur = EndOf(m, cur);
  }
  return out;
}

namespace {

double LoadValue(const MoveLoad& L, FeedTarget t) {
  return t == FeedTarget::kRemovalRate ? L.mrrMm3PerMin : L.chipThicknessMm;
}

}  // namespace

Adherence MeasureAdherence(const std::vector<MoveLoad>& loads, FeedTarget target, double value, double tol) {
  Adherence a;
  for (const MoveLoad& L : loads) {
    if (L.rapid || !(L.removedMm3 > 0)) continue;
    a.cuttingTimeS += L.timeS;
    if (std::fabs(LoadValue(L, target) - value) <= tol * value) a.withinS += L.timeS;
  }
  return a;
}

gbuf::Expected<FeedControlResult> ScheduleFeeds(const gbuf::Raster<double>& stock, const Toolpath& tp,
                                                const ToolTable& tools, const SimOptions& sim,
                                                const FeedControlOptions& fc) {
  if (!(fc.value > 0) || !std::isfinite(fc.value))
    return Status(ErrorCode::kInvalidArgument, "feed control target must be positive, got " + gbuf::FormatFixed(fc.value, 6));
  if (!(fc.minFeedMmPerMin > 0) || !(fc.maxFeedMmPerMin >= fc.minFeedMmPerMin) || !std::isfinite(fc.maxFeedMmPerMin))
    return Status(ErrorCode::kInvalidArgument, "feed control needs 0 < min feed (" + gbuf::FormatFixed(fc.minFeedMmPerMin, 3) +
                                                   ") <= max feed (" + gbuf::FormatFixed(fc.maxFeedMmPerMin, 3) + ") mm/min");
  if (!(fc.pieceMm > 0)) return Status(ErrorCode::kInvalidArgument, "feed control piece length must be positive");
  const double airFeed = fc.airFeedMmPerMin > 0 ? fc.airFeedMmPerMin : fc.maxFeedMmPerMin;

  std::vector<int64_t> origin;
  Toolpath pieces = SplitFeeds(tp, fc.pieceMm, &origin);
  gbuf::Raster<double> work = stock.Clone();
  SimOptions so = sim;
  so.part = nullptr;
  so.trackOwner = false;
  auto r = Simulate(work, pieces, tools, so);
  if (!r) return r.status();

  FeedControlResult res;
  // Desired feed per move of `pieces` (NaN: keep the move as it is).
  std::vector<double> feed(pieces.size(), std::nan(""));
  for (const MoveLoad& L : r->moves) {
    const Move& m = pieces.moves()[static_cast<size_t>(L.move)];
    if (!std::holds_alternative<Feed>(m) && !std::holds_alternative<Arc>(m)) continue;
    ++res.piecesScheduled;
    double perFeed = 0;  // load per unit feed, at this piece's engagement
    if (fc.target == FeedTarget::kRemovalRate) {
      perFeed = L.lengthMm > 0 ? L.removedMm3 / L.lengthMm : 0;
    } else {
      if (L.removedMm3 > 0 && !(L.rpm > 0))
        return Status(ErrorCode::kInvalidArgument, "chip-load control: program line " + std::to_string(L.line) +
                                                       " cuts with no spindle speed (S word) in effect");
      perFeed = L.feedMmPerMin > 0 ? L.chipThicknessMm / L.feedMmPerMin : 0;
    }
    double f;
    // In air: the piece removes (next to) nothing — below 1e-6 mm³, a micrometre over a
    // fraction of one pixel. Everything that cuts stays within [min, max].
    if (!(L.removedMm3 > 1e-6) || !(perFeed > 0)) {
      f = airFeed;
      ++res.inAir;
    } else {
      f = fc.value / perFeed;
      if (f < fc.minFeedMmPerMin) {
        f = fc.minFeedMmPerMin;
        ++res.clampedLow;
      } else if (f > fc.maxFeedMmPerMin) {
        f = fc.maxFeedMmPerMin;
        ++res.clampedHigh;
      }
    }
    feed[static_cast<size_t>(L.move)] = f;
  }

  // Rebuild, joining runs of pieces of one move whose feeds agree within mergeTol.
  Toolpath out(tp.start());
  Point3 cur = tp.start();
  size_t k = 0;
  while (k < pieces.size()) {
    const Move& m = pieces.moves()[k];
    if (std::isnan(feed[k])) {
      out.Add(m, pieces.line(k));
      cur = EndOf(m, cur);
      ++k;
      continue;
    }
    if (auto* a = std::get_if<Arc>(&m)) {
      Arc b = *a;
      b.feedMmPerMin = feed[k];
      out.Add(b, pieces.line(k));
      cur = EndOf(m, cur);
      ++k;
      continue;
    }
    // A run of feed pieces from one original move.
    double lo = feed[k], hi = feed[k], length = 0, time = 0;
    size_t e = k;
    Point3 p = cur;
    while (e < pieces.size() && origin[e] == origin[k] && !std::isnan(feed[e]) &&
           std::holds_alternative<Feed>(pieces.moves()[e])) {
      const double nlo = std::min(lo, feed[e]), nhi = std::max(hi, feed[e]);
      if (nhi > nlo * (1 + fc.mergeTol)) break;
      lo = nlo;
      hi = nhi;
      const Point3 q = std::get<Feed>(pieces.moves()[e]).to;
      const double l = Distance(p, q);
      length += l;
      time += l / feed[e];
      p = q;
      ++e;
    }
    Feed f = std::get<Feed>(pieces.moves()[e - 1]);
    f.feedMmPerMin = time > 0 ? length / time : feed[k];
    out.Add(f, pieces.line(k));
    cur = p;
    k = e;
  }
  res.movesOut = static_cast<int64_t>(out.size());
  res.program = std::move(out);
  return res;
}

}  // namespace cam
