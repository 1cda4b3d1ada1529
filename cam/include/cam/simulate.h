// Simulation of a program on a stock height field, move by move: what each move cuts, how hard it
// loads the tool, and whether anything but the flutes touches material.
//
// The stock is the top of material at pixel centres (kNoHit where there is none). Each motion
// lowers it to the lower envelope of the tool swept along the move (SegmentLowerEnvelope: a
// capsule for a ball, a clipped disc for a flat, golden section to 1e-10 of the segment for the
// other profiles). Arcs and helices are split into chords of sagitta δ ≤ `arcChordTolMm` (the
// δ actually used is reported, `maxSagittaMm`): the chords lie within δ of the curve, so the
// machined surface is within δ of the exact one along its normal — in z, δ·√(1 + slope²), which
// grows on the swept volume's steep sides (the tool's rim). Straight moves: exact to rounding.
//
// Tool load per move (one pixel = one column of material of h² mm²):
//   removed volume  Σ (stock before − stock after)·h² over the pixels the move lowers
//   MRR             removed volume / nominal move time (length / programmed feed)
//   axial depth ap  the deepest cut of the move at any pixel
//   radial width ae the extent, across the direction of travel, of the pixels the move lowers
//   engagement φ    acos(1 − 2·ae/Deff), Deff the cutting diameter at depth ap (2·RhoAtHeight)
//   chip thickness  hex = fz·sin κ·(sin φ if φ < 90°, else 1), fz = feed / (rpm·flutes), κ the
//                   angle between the tool axis and the normal of the cutting surface at depth ap
//                   (90° on a flat end mill's side, asin(Deff/D) on a ball)
// Shank and holder: flat discs at the flute length and at the reach above the tip, swept with
// the same envelope. A pixel collides when its material stands above the highest point the
// flutes reach there during the move (what the flutes pass through first they cut: a plunge
// makes its own hole) and above the disc's lowest point there; the depth is how far above.
// Threads: bands of rows run in parallel, each taking the moves in program order, so every
// pixel sees the moves in order and per-move figures are those of the sequential simulation.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cam/cutter.h"
#include "toolpath/toolpath.h"
#include "cam/verify.h"
#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"

namespace cam {

// The tools a program uses, by T number. `fallback` serves numbers not listed, and the moves
// before the program's first tool change; without it those moves use the first change's tool.
struct ToolTable {
  std::map<int, Cutter> tools;
  std::optional<Cutter> fallback;
  // The cutter for tool `number`, or nullptr.
  const Cutter* Find(int number) const;
};

struct MoveLoad {
  int64_t move = 0;   // index in the program
  int32_t line = -1;  // program line (−1 when the program was not read from G-code)
  int32_t op = 0;     // operation (tool) index
  bool rapid = false;
  double lengthMm = 0;
  double feedMmPerMin = 0;  // programmed (rapids: the rapid rate)
  double timeS = 0;         // nominal: length / feed
  double removedMm3 = 0;
  double mrrMm3PerMin = 0;
  double axialDepthMm = 0;
  double radialWidthMm = 0;
  double engagementDeg = 0;
  double effectiveDiameterMm = 0;
  double chipThicknessMm = 0;  // 0 when the spindle speed is unknown
  double rpm = 0;
};

struct Collision {
  // kFloor: the tool goes below the stock's floor inside its footprint (into the fixture).
  enum class Kind { kRapid, kShank, kHolder, kSpindleOff, kFloor };
  Kind kind = Kind::kRapid;
  int64_t move = 0;
  int32_t line = -1;
  double x = 0, y = 0;   // where the material reaches deepest into the tool's non-cutting part
  double depthMm = 0;    // how far: material above the shank/holder bottom, or the rapid's cut
};
const char* CollisionKindName(Collision::Kind k);  // "rapid", "shank", "holder", "spindle_off", "floor"

struct Operation {
  int tool = 0;              // T number (0: before any tool change, the fallback tool)
  std::string toolSpec;
  int64_t firstMove = 0, endMove = 0;  // program move range [first, end)
  int32_t firstLine = -1;
  double removedMm3 = 0;
  double cuttingTimeS = 0;   // nominal time of moves that removed material
  double feedTimeS = 0;      // nominal time of all feed moves
  double maxMrrMm3PerMin = 0;
  std::optional<DeviationStats> deviation;  // after this operation, when a part is given
};

struct SimOptions {
  double arcChordTolMm = 0.001;
  double rapidMmPerMin = 5000;     // for the nominal time of rapids
  double collisionTolMm = 1e-4;    // material deeper than this into shank, holder or a rapid
  double cutTolMm = 1e-6;          // a pixel lowered by less is not counted as cut
  // The stock's bottom: material is counted between it and the top (a cut below it goes through
  // the stock into the fixture, and removes nothing more).
  double floorZ = -std::numeric_limits<double>::infinity();
  // Deviation after each operation, when set.
  const gbuf::Raster<double>* part = nullptr;
  Region region{-1e300, -1e300, 1e300, 1e300};
  double gougeTolMm = 0.002;
  bool trackOwner = true;          // which move last lowered each pixel (for gouge reports)
};

struct SimResult {
  std::vector<MoveLoad> moves;          // one per motion move, in program order
  std::vector<Collision> collisions;    // in program order
  std::vector<Operation> operations;
  gbuf::Raster<int32_t> owner;          // move index that last lowered each pixel, −1: none
  int64_t segments = 0;
  int64_t pixelUpdates = 0;             // envelope evaluations
  double removedMm3 = 0;
  double maxSagittaMm = 0;              // largest chord sagitta used for arcs
  bool shankChecked = false, holderChecked = false;  // some tool had the lengths to check
};

// Simulates `tp` on `stock` (lowered in place). Fails on a tool number the table cannot serve
// (kUnknownTool naming the program line).
gbuf::Expected<SimResult> Simulate(gbuf::Raster<double>& stock, const toolpath::Toolpath& tp, const ToolTable& tools,
                                   const SimOptions& opt = {});

// The same simulation a strip of rows at a time, for a grid too large for memory (a
// verification in tiles): Plan reads the program once; Sweep runs every operation, in order, over
// one strip of whole rows (each pixel's result depends only on the moves and that pixel, so a strip
// needs no halo for itself; a caller that needs neighbours, e.g. the scallop mask, sweeps halo
// rows too and marks them as not its own); Finish gives the per-move loads, collisions and
// per-operation figures over every strip's own rows. Each strip's row 0 must be a row of the whole
// grid that is a multiple of kSimBandRows, and its own rows [coreLo, coreHi) multiples of it from
// there (or the strip's end): the bands of rows the sweep runs in parallel are then the whole
// grid's, and a band is counted by exactly one strip. Strips may come in any order. The loads
// summed over strips are those of Simulate but for the order of the sums (last-bit
// differences); every pixel's result is Simulate's to the last bit (pixel centres are the whole
// grid's).
constexpr int kSimBandRows = 16;
class TiledSimulation {
 public:
  // Fails as Simulate does (kUnknownTool). opt.part is not used: Sweep takes each strip's part.
  static gbuf::Expected<std::unique_ptr<TiledSimulation>> Plan(const toolpath::Toolpath& tp, const ToolTable& tools,
                                                               const SimOptions& opt);
  ~TiledSimulation();
  // Lowers `stock` (a strip of whole rows; its row 0 is row `row0` of `whole`, whose pixel
  // centres it uses) by every operation; with `owner`, writes the move that last lowered each
  // pixel; with `part` (the strip's), adds the strip's own rows to each operation's deviation.
  void Sweep(gbuf::Raster<double>& stock, gbuf::Raster<int32_t>* owner, const gbuf::Grid& whole, int row0, int coreLo,
             int coreHi, const gbuf::Raster<double>* part);
  // The result over the strips swept (owner empty). Call once.
  SimResult Finish();

 private:
  TiledSimulation();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Gouges as regions: 8-connected pixels deeper than `tolMm` below the part, deepest first, at
// most `maxCount`; each names its deepest pixel and the move that cut it (from `owner`).
struct Gouge {
  double depthMm = 0;  // > 0
  double x = 0, y = 0;
  int64_t pixels = 0;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // bounding box of the region's pixel centres
  int64_t move = -1;
};
// The same from strips: the pixels deeper than `tolMm` of rows [rowLo, rowHi) of a strip whose
// row 0 is row `row0` of `whole`, appended to `out`; then the regions of all of them
// (gridNx: the whole grid's width). FindGouges is these two over one strip. Of equal depths in a
// region its first pixel in row-major order is named; of regions of equal depth the one that
// starts first comes first.
struct GougePixel {
  int64_t index;  // row-major in the whole grid
  double depthMm;
  int32_t move;
  double x, y;
};
void AppendGougePixels(const gbuf::Raster<double>& deviation, const gbuf::Raster<int32_t>* owner, int rowLo, int rowHi,
                       const gbuf::Grid& whole, int row0, double tolMm, std::vector<GougePixel>& out);
std::vector<Gouge> GougeRegions(std::vector<GougePixel> pixels, int64_t gridNx, size_t maxCount);
std::vector<Gouge> FindGouges(const gbuf::Raster<double>& deviation, const gbuf::Raster<int32_t>* owner,
                              double tolMm, size_t maxCount);

}  // namespace cam
