// Feed-rate control on a roughing program: the rescheduled program, simulated again like any
// other, keeps the removal rate (or chip load) on target for most of the cutting time; the path
// is unchanged (same removed volume, same machined stock); impossible options are refused.
#include <gtest/gtest.h>

#include <cmath>

#include "cam/feed_control.h"

using gbuf::Grid;
using gbuf::Raster;

namespace {

// Z-level roughing of a 60 × 40 × 6 mm layer with a 10 mm end mill: two 3 mm levels, zig-zag
// passes along X at 6 mm step-over from outside the block (the first pass cuts 7 mm wide), at one
// constant feed.
toolpath::Toolpath Roughing(double feed) {
  toolpath::Toolpath tp({-10, 2, 20});
  tp.Add(toolpath::ToolChange{1, "flat 10"});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 10000});
  for (double z : {7.0, 4.0}) {
    tp.Add(toolpath::Rapid{{-10, 2, 20}});
    tp.Add(toolpath::Rapid{{-10, 2, z}});
    bool fwd = true;
    for (double y = 2; y <= 38 + 1e-9; y += 6) {
      if (y > 2) tp.Add(toolpath::Feed{{fwd ? -10.0 : 70.0, y, z}, feed});
      tp.Add(toolpath::Feed{{fwd ? 70.0 : -10.0, y, z}, feed});
      fwd = !fwd;
    }
    tp.Add(toolpath::Rapid{{fwd ? -10.0 : 70.0, 38, 20}});
  }
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kOff, 0});
  return tp;
}

struct Block {
  Grid g = Grid::Covering(-20, -10, 80, 50, 0.1);
  Raster<double> stock = cam::BoxStock(g, 0, 0, 60, 40, 10);
  cam::ToolTable tools;
  Block() { tools.tools[1] = *cam::ParseToolSpec("flat:10,flutes=2"); }
};

cam::SimResult Sim(const Block& s, const toolpath::Toolpath& tp, Raster<double>* out = nullptr) {
  Raster<double> st = s.stock.Clone();
  auto r = cam::Simulate(st, tp, s.tools);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (out) *out = std::move(st);
  return std::move(r).value();
}

}  // namespace

TEST(FeedControl, RemovalRateStaysOnTarget) {
  const Block s;
  const double target = 6000;  // mm³/min: 333 mm/min at ae = 6, ap = 3
  cam::FeedControlOptions fc;
  fc.value = target;
  fc.minFeedMmPerMin = 50;
  fc.maxFeedMmPerMin = 3000;
  fc.airFeedMmPerMin = 4000;
  fc.pieceMm = 1.0;
  const toolpath::Toolpath orig = Roughing(400);
  auto r = cam::ScheduleFeeds(s.stock, orig, s.tools, {}, fc);
  ASSERT_TRUE(r.ok()) << r.status().ToString();

  Raster<double> a, b;
  const cam::SimResult before = Sim(s, orig, &a);
  const cam::SimResult after = Sim(s, r->program, &b);
  // The path is the same: the same material goes, the stock ends the same.
  EXPECT_NEAR(after.removedMm3, before.removedMm3, 1e-9 * before.removedMm3);
  for (size_t i = 0; i < a.values().size(); ++i) {
    if (a.values()[i] != b.values()[i]) {
      ASSERT_NEAR(a.values()[i], b.values()[i], 1e-9);  // pieces: rounding
    }
  }
  // On target, measured on the new program's own moves...
  const cam::Adherence ad = cam::MeasureAdherence(after.moves, cam::FeedTarget::kRemovalRate, target, 0.15);
  EXPECT_GE(ad.Fraction(), 0.9);
  // ...and on pieces four times finer than the schedule's, where engagement changes inside a piece.
  const cam::SimResult fine = Sim(s, cam::SplitFeeds(r->program, 0.25));
  const cam::Adherence af = cam::MeasureAdherence(fine.moves, cam::FeedTarget::kRemovalRate, target, 0.15);
  EXPECT_GE(af.Fraction(), 0.9);
  // The constant feed does not: full-width and partial passes load the tool differently.
  const cam::SimResult origFine = Sim(s, cam::SplitFeeds(orig, 0.25));
  const cam::Adherence ao = cam::MeasureAdherence(origFine.moves, cam::FeedTarget::kRemovalRate, target, 0.15);
  EXPECT_LT(ao.Fraction(), 0.5);
  // Feeds within the limits; air at the air feed.
  double airTime = 0;
  for (const cam::MoveLoad& L : after.moves) {
    if (L.rapid) continue;
    if (L.removedMm3 == 0) {
      EXPECT_NEAR(L.feedMmPerMin, 4000, 1e-9);
      airTime += L.timeS;
    } else {
      EXPECT_GE(L.feedMmPerMin, 50 - 1e-9);
      EXPECT_LE(L.feedMmPerMin, 3000 + 1e-9) << "cutting pieces stay within --max-feed";
    }
  }
  EXPECT_GT(airTime, 0);
  EXPECT_LT(r->movesOut, static_cast<int64_t>(cam::SplitFeeds(orig, 1.0).size())) << "equal pieces merge again";
  std::printf("[feed control] MRR within 15%%: %.1f %% of cutting time (moves), %.1f %% (0.25 mm pieces); "
              "constant feed: %.1f %%; %lld moves from %zu; cutting time %.1f s -> %.1f s\n",
              100 * ad.Fraction(), 100 * af.Fraction(), 100 * ao.Fraction(), static_cast<long long>(r->movesOut),
              orig.size(), ao.cuttingTimeS, af.cuttingTimeS);
}

TEST(FeedControl, ChipLoadStaysOnTarget) {
  const Block s;
  cam::FeedControlOptions fc;
  fc.target = cam::FeedTarget::kChipLoad;
  fc.value = 0.02;  // mm per tooth at the widest chip: 400 mm/min where φ ≥ 90°
  fc.minFeedMmPerMin = 50;
  fc.maxFeedMmPerMin = 3000;
  auto r = cam::ScheduleFeeds(s.stock, Roughing(800), s.tools, {}, fc);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const cam::SimResult after = Sim(s, r->program);
  const cam::Adherence ad = cam::MeasureAdherence(after.moves, cam::FeedTarget::kChipLoad, 0.02, 0.15);
  EXPECT_GE(ad.Fraction(), 0.9);
  // Full passes (φ > 90°): hex = fz, so F = 0.02 · 10000 · 2, within the 5 % that lets pieces
  // of one move join.
  bool sawFull = false;
  for (const cam::MoveLoad& L : after.moves)
    if (L.engagementDeg > 95 && L.lengthMm > 5) {
      EXPECT_NEAR(L.feedMmPerMin, 400, 400 * 0.05);
      sawFull = true;
    }
  EXPECT_TRUE(sawFull);
}

TEST(FeedControl, RefusesImpossibleOptions) {
  const Block s;
  cam::FeedControlOptions fc;
  fc.value = 0;
  EXPECT_EQ(cam::ScheduleFeeds(s.stock, Roughing(400), s.tools, {}, fc).status().code(), gbuf::ErrorCode::kInvalidArgument);
  fc.value = 1000;
  fc.minFeedMmPerMin = 500;
  fc.maxFeedMmPerMin = 100;
  auto r = cam::ScheduleFeeds(s.stock, Roughing(400), s.tools, {}, fc);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("min feed"), std::string::npos);
  // Chip load needs a spindle speed.
  toolpath::Toolpath noS = Roughing(400);
  toolpath::Toolpath stripped(noS.start());
  for (const toolpath::Move& m : noS.moves())
    if (!std::holds_alternative<toolpath::Spindle>(m)) stripped.Add(m);
  fc = {};
  fc.target = cam::FeedTarget::kChipLoad;
  fc.value = 0.02;
  auto c = cam::ScheduleFeeds(s.stock, stripped, s.tools, {}, fc);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("spindle speed"), std::string::npos);
}
