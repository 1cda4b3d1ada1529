// gbcam cl in tiles (--mem-limit, --tile/--tiles) and gbcam cl-merge: parse, call jobs/cl_tiles.h,
// print. The work is the library's.
#include <charconv>
#include <cstdio>
#include <string>

#include "commands.h"
#include "gbuf/base/number_format.h"
#include "jobs/cl_map.h"
#include "jobs/cl_tiles.h"
#include "progress.h"

namespace app {

namespace {

bool ParsePair(const std::string& s, int& a, int& b) {
  const char* end = s.data() + s.size();
  auto r1 = std::from_chars(s.data(), end, a);
  if (r1.ec != std::errc() || r1.ptr == end || *r1.ptr != ',') return false;
  auto r2 = std::from_chars(r1.ptr + 1, end, b);
  return r2.ec == std::errc() && r2.ptr == end;
}

void Print(const jobs::ClTilesResult& r, const cam::Cutter& tool, const gbuf::Grid& g, double seconds,
           const std::string& what, const std::string& out) {
  std::printf("cl %s %d x %d samples at %s mm (exact, %s): tip z %s .. %s mm in %s s; checksum %016llx -> %s\n",
              tool.Spec().c_str(), g.nx, g.ny, gbuf::FormatFixed(g.h, 6).c_str(), what.c_str(),
              gbuf::FormatFixed(r.zLo, 4).c_str(), gbuf::FormatFixed(r.zHi, 4).c_str(),
              gbuf::FormatFixed(seconds, 3).c_str(), static_cast<unsigned long long>(r.checksum), out.c_str());
  if (r.shankRing || r.holderRing) std::printf("shank/holder raise %lld samples\n", static_cast<long long>(r.ringRaised));
}

}  // namespace

int RunClTiles(const ClArgs& a, const jobs::ClMapRequest& rq, const cam::Cutter& tool) {
  int64_t budget = jobs::DefaultMemLimitBytes();
  if (!a.memLimit.empty()) {
    auto m = jobs::ParseMemSize(a.memLimit);
    if (!m) return Fail(m.status().message());
    budget = *m;
  }
  if (a.tile.empty() != a.tiles.empty()) return Fail("--tile I,J and --tiles NX,NY go together (a tile job)");
  const bool tileJob = !a.tile.empty();
  const bool fits = jobs::FitsInOnePiece(rq.grid, budget);
  if (!tileJob && fits) {
    // One piece: RunCl's own path, within the budget.
    if (auto s = rq.grid.Validate(); !s.ok()) return Fail(s.ToString());
    return -1;
  }
  const std::string why = tileJob ? "a tile job" : "the map's " + std::to_string((rq.grid.size() * jobs::kClBytesPerSample) >> 20) +
                                                       " MiB exceed --mem-limit " + std::to_string(budget >> 20) + " MiB";
  if (a.out.empty() || !a.csv.empty() || !a.interval.empty() || a.oracle)
    return Fail("tiles (" + why + ") write --out FILE.exr only: no --csv, --interval or --oracle");
  if (auto s = rq.grid.Validate(); !s.ok()) return Fail(s.ToString());
  const double reach = jobs::ClReachMm(rq);
  Progress pr = Progress::ForTerminal();
  Stopwatch sw;
  if (tileJob) {
    int I, J, nx, ny;
    if (!ParsePair(a.tile, I, J)) return Fail("--tile expects I,J (whole numbers), got '" + a.tile + "'");
    if (!ParsePair(a.tiles, nx, ny)) return Fail("--tiles expects NX,NY (whole numbers), got '" + a.tiles + "'");
    auto split = jobs::SplitGrid(rq.grid, nx, ny, reach, reach);
    if (!split) return Fail(split.status().message());
    const cam::GridWindow w = split->Window(std::max(0, std::min(I, nx - 1)), std::max(0, std::min(J, ny - 1)));
    if (!jobs::FitsInOnePiece(rq.grid.Sub(0, 0, w.nx, w.ny), budget))
      return Fail("tile " + a.tile + " of " + a.tiles + " exceeds --mem-limit " + std::to_string(budget >> 20) + " MiB: use more tiles");
    pr.Stage("exact inverse offset, tile " + a.tile + " of " + a.tiles);
    auto r = jobs::WriteClMapTile(rq, *split, I, J, a.out);
    if (!r) return Fail(r.status().message());
    pr.Done(sw.Seconds());
    Print(*r, tool, rq.grid, sw.Seconds(),
          "tile " + a.tile + " of " + a.tiles + ": samples " + std::to_string(w.i0) + ".." + std::to_string(w.i0 + w.nx - 1) +
              " x " + std::to_string(w.j0) + ".." + std::to_string(w.j0 + w.ny - 1) + ", halo " + gbuf::FormatFixed(reach, 3) + " mm",
          a.out);
    return 0;
  }
  auto split = jobs::SplitForBudget(rq.grid, budget, reach);
  if (!split) return Fail(split.status().message());
  pr.Stage("exact inverse offset on " + std::to_string(rq.grid.nx) + " x " + std::to_string(rq.grid.ny) + " samples in " +
           std::to_string(split->nx) + " x " + std::to_string(split->ny) + " tiles (" + why + ")");
  auto r = [&] {
    CooperativeInterrupt ctrlC;  // Ctrl-C stops between tiles
    return jobs::WriteClMapTiled(rq, *split, a.out, {}, &pr);
  }();
  if (!r) return FailWith(r.status());
  pr.Done(sw.Seconds());
  Print(*r, tool, rq.grid, sw.Seconds(),
        std::to_string(split->nx) + " x " + std::to_string(split->ny) + " tiles under " + std::to_string(budget >> 20) +
            " MiB, halo " + gbuf::FormatFixed(reach, 3) + " mm",
        a.out);
  return 0;
}

int RunClMerge(const ClMergeArgs& a) {
  Stopwatch sw;
  auto m = jobs::MergeClTiles(a.tiles, a.out);
  if (!m) return Fail(m.status().ToString());
  std::printf("cl-merge %d x %d tiles into %d x %d samples in %s s -> %s\n", m->tilesX, m->tilesY, m->grid.nx, m->grid.ny,
              gbuf::FormatFixed(sw.Seconds(), 3).c_str(), a.out.c_str());
  return 0;
}

}  // namespace app
