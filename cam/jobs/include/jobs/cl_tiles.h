// The CL map in tiles under a memory budget (issue 19, item 5): a map whose working set exceeds
// the budget is computed tile by tile and written to its EXR a strip of tiles at a time, and one
// tile can be computed alone (a tile job: `gbcam cl … --tile I,J --tiles NX,NY`) and the tiles
// merged afterwards. Every way gives the map in one piece to the last bit: each tile runs the exact
// inverse offset on a window of the whole grid (cam::InverseOffsetExactWindow: the whole grid's
// coordinates and index ranges), and a sample's value depends only on the triangles within the
// tool's reach of it — the halo a tile needs is the reach of the widest part of the tool (cutter,
// shank or holder ring, plus a CSG mesh's δ).
//
// Only the exact CL model is tiled (the default for meshes and CSG parts); certified and sampled
// maps render depth planes whose pixel centres a tile would round differently, and are refused
// beyond the budget.
//
// Errors: kInvalidArgument naming the value (a tile outside the split, a halo below the reach, a
// budget too small for one row of tiles); file errors name the file. Threads: each tile in
// parallel inside (oneTBB); the functions themselves run one at a time per output file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "cam/exact_offset.h"
#include "gbuf/base/progress.h"
#include "gbuf/base/status.h"
#include "gbuf/grid.h"
#include "jobs/cl_map.h"

namespace jobs {

// "256M", "2G", "512K", "1T" or plain bytes (powers of 1024); an error naming `what` and the text.
gbuf::Expected<int64_t> ParseMemSize(std::string_view s, std::string_view what = "--mem-limit");
// The default budget: a quarter of the machine's physical memory (at least 256 MiB).
int64_t DefaultMemLimitBytes();

// The one memory budget every command checks before it allocates its grids (--mem-limit, else
// DefaultMemLimitBytes()): ok when `needBytes` fits `budgetBytes`, else kTooLarge saying what
// needs how many MiB against which budget, and what lowers the need. A command that can work in
// tiles or strips (cl, verify) does so instead of refusing.
gbuf::Status CheckMemory(std::string_view what, int64_t needBytes, int64_t budgetBytes);
// Bytes the exact CL map holds per sample while computing it (the raster, the kernel's tile and
// band state; measured on the bunny at 0.01 mm: ~17 B in one piece, rounded up), and per sample of
// a strip waiting to be written (the doubles and the file's float pairs).
constexpr int64_t kClBytesPerSample = 24;
constexpr int64_t kStripBytesPerSample = 16;
// Held whatever the grid: the program, the part, the set-up (a margin, not a measurement of each part).
constexpr int64_t kClFixedBytes = int64_t{64} << 20;

// A grid split into nx × ny near-equal tiles: tile (I, J) has columns [⌊I·gx/nx⌋, ⌊(I+1)·gx/nx⌋).
struct TileSplit {
  gbuf::Grid grid;
  int nx = 1, ny = 1;
  double haloMm = 0;  // the reach each tile's result depends on
  cam::GridWindow Window(int I, int J) const;
};
// kInvalidArgument: counts below 1 or above the grid's samples, a halo below `reachMm`.
gbuf::Expected<TileSplit> SplitGrid(const gbuf::Grid& grid, int tilesX, int tilesY, double haloMm, double reachMm);
// The split whose working set (one tile computing, one strip of tiles waiting) fits `budgetBytes`.
gbuf::Expected<TileSplit> SplitForBudget(const gbuf::Grid& grid, int64_t budgetBytes, double reachMm);
// Whether the map fits the budget in one piece.
bool FitsInOnePiece(const gbuf::Grid& grid, int64_t budgetBytes);

// The reach of the tool in r (the halo a tile needs), mm.
double ClReachMm(const ClMapRequest& r);

struct ClTilesResult {
  TileSplit split;
  int tilesComputed = 0;
  double zLo = 0, zHi = 0;   // the map's range, mm
  uint64_t checksum = 0;     // MapChecksum of the doubles computed (the same for the map in one piece)
  int64_t ringRaised = 0;
  bool shankRing = false, holderRing = false;
  cam::ClBound bound;
  cam::ExactOffsetStats stats;  // summed over the tiles
};

// An order-free checksum of a map's doubles by their bits and grid indices (equal iff the same
// doubles at the same samples, but for a 2^-64 chance): for comparing a tiled map with one piece.
uint64_t SampleChecksum(int64_t index, double v);
uint64_t MapChecksum(const gbuf::Raster<double>& wholeMap);

// The whole map of r (r.interval and r.oracle unsupported) in the tiles of `split`, written to
// `outExr` a strip of tiles at a time (the highest first), the grid in the header as
// WritePlaneExr writes it. `progress(done, total)` after each tile; `reporter` (may be null)
// hears each tile as Advance(done, total, "tiles") and is asked Cancelled() between tiles: a
// cancelled map returns ErrorCode::kCancelled and leaves no output (the file is written whole or
// not at all).
gbuf::Expected<ClTilesResult> WriteClMapTiled(const ClMapRequest& r, const TileSplit& split, const std::string& outExr,
                                              const std::function<void(int, int)>& progress = {},
                                              gbuf::Progress* reporter = nullptr);

// One tile job: tile (I, J) of `split`, written to `outExr` as its own plane with its place in the
// whole map in the header (gbcam:tile, gbcam:tiles, gbcam:window, gbcam:whole_*).
gbuf::Expected<ClTilesResult> WriteClMapTile(const ClMapRequest& r, const TileSplit& split, int I, int J,
                                             const std::string& outExr);

struct MergeResult {
  gbuf::Grid grid;
  int tilesX = 0, tilesY = 0;
};
// The tiles of one split (every tile exactly once, any order) into the whole map's EXR, a file row
// at a time; their float pairs copied as stored, so the file equals the map written in one piece.
// Errors name the tile file: not a tile, of another map or split, missing or given twice.
gbuf::Expected<MergeResult> MergeClTiles(const std::vector<std::string>& tiles, const std::string& outExr);

}  // namespace jobs
