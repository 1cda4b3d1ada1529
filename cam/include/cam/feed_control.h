// Feed-rate control: a new program whose feeds follow the tool load.
//
// Every straight feed move is cut into pieces of at most `pieceMm`; the pieces are simulated in
// order on the stock (Simulate), and each gets the feed that makes its load the target:
//   removal rate: F = target · L / V            (V the piece's removed volume, L its length)
//   chip load:    F = target · rpm · flutes / (sin κ · radial thinning)   (see simulate.h)
// clamped to [minFeed, maxFeed]. A piece that removes nothing (below 1e-6 mm³) is in air and
// gets `airFeed`. Neighbouring pieces of one move whose feeds differ by less than `mergeTol` are
// joined again, with the feed that keeps their total time (so their joint load stays on target):
// a move ends up split where its engagement changes, at the resolution of `pieceMm`. Loads are
// rates over the nominal time (length / feed): acceleration on short pieces is not in them. Arcs keep one feed each (the arc's mean load); rapids, drilling
// cycles and everything else are copied as they are. The result is an ordinary program: verify it
// like any other (the figures of the rescheduled program are measured, not assumed).
#pragma once

#include <cstdint>
#include <vector>

#include "cam/simulate.h"

namespace cam {

enum class FeedTarget { kRemovalRate /*mm³/min*/, kChipLoad /*mm*/ };

struct FeedControlOptions {
  FeedTarget target = FeedTarget::kRemovalRate;
  double value = 0;
  double minFeedMmPerMin = 10;
  double maxFeedMmPerMin = 5000;
  double airFeedMmPerMin = 0;  // 0: maxFeed
  double pieceMm = 1.0;
  double mergeTol = 0.05;
};

struct FeedControlResult {
  toolpath::Toolpath program;
  int64_t piecesScheduled = 0;  // feed pieces after splitting
  int64_t movesOut = 0;         // moves of the new program
  int64_t clampedLow = 0, clampedHigh = 0, inAir = 0;  // pieces
};

// Fails when the options are impossible (non-positive target, min > max) or when chip-load
// control meets a cut without a spindle speed.
gbuf::Expected<FeedControlResult> ScheduleFeeds(const gbuf::Raster<double>& stock, const toolpath::Toolpath& tp,
                                                const ToolTable& tools, const SimOptions& sim,
                                                const FeedControlOptions& fc);

// The program with every straight feed move cut into equal pieces of at most `pieceMm`
// (source lines kept). `origin`, when given, receives each new move's index in `tp`.
toolpath::Toolpath SplitFeeds(const toolpath::Toolpath& tp, double pieceMm, std::vector<int64_t>* origin = nullptr);

// How well loads follow a target: the share of cutting time (moves that removed material,
// nominal time) whose removal rate (or chip thickness) is within ±tol of the target.
struct Adherence {
  double cuttingTimeS = 0;
  double withinS = 0;
  double Fraction() const { return cuttingTimeS > 0 ? withinS / cuttingTimeS : 1.0; }
};
Adherence MeasureAdherence(const std::vector<MoveLoad>& loads, FeedTarget target, double value, double tol);

}  // namespace cam
