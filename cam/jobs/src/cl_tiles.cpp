#include "jobs/cl_tiles.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <limits>
#include <memory>
#include <optional>

#include "cam/cl_model.h"
#include "gbuf/base/number_format.h"
#include "gbuf/image_io.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::Status;

gbuf::Expected<int64_t> ParseMemSize(std::string_view s, std::string_view what) {
  auto bad = [&](const std::string& why) {
    return Status(ErrorCode::kInvalidArgument,
                  std::string(what) + " expects a size like 256M, 2G or 1048576 (bytes), got '" + std::string(s) + "'" + why);
  };
  if (s.empty()) return bad("");
  int shift = 0;
  std::string_view num = s;
  switch (s.back()) {
    case 'K': case 'k': shift = 10; break;
    case 'M': case 'm': shift = 20; break;
    case 'G': case 'g': shift = 30; break;
    case 'T': case 't': shift = 40; break;
    default: break;
  }
  if (shift) num.remove_suffix(1);
  double v = 0;
  auto [p, ec] = std::from_chars(num.data(), num.data() + num.size(), v);
  if (ec != std::errc() || p != num.data() + num.size() || !std::isfinite(v)) return bad("");
  const double bytes = std::ldexp(v, shift);
  if (!(bytes >= 1)) return bad(": must be at least 1 byte");
  if (bytes > 0x1p60) return bad(": too large");
  return static_cast<int64_t>(bytes);
}

int64_t DefaultMemLimitBytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  const int64_t phys = pages > 0 && page > 0 ? static_cast<int64_t>(pages) * page : int64_t{4} << 30;
  return std::max<int64_t>(phys / 4, int64_t{256} << 20);
}

gbuf::Status CheckMemory(std::string_view what, int64_t needBytes, int64_t budgetBytes) {
  if (budgetBytes <= 0 || needBytes <= budgetBytes) return {};
  return gbuf::Status(gbuf::ErrorCode::kTooLarge,
                      std::string(what) + ": about " + std::to_string((needBytes + (1 << 20) - 1) >> 20) +
                          " MiB needed, over the memory budget of " + std::to_string(budgetBytes >> 20) +
                          " MiB (--mem-limit SIZE raises it, up to what the machine has; a coarser pitch lowers the need)");
}

cam::GridWindow TileSplit::Window(int I, int J) const {
  auto cut = [](int n, int k, int parts) { return static_cast<int>(static_cast<int64_t>(n) * k / parts); };
  const int i0 = cut(grid.nx, I, nx), i1 = cut(grid.nx, I + 1, nx);
  const int j0 = cut(grid.ny, J, ny), j1 = cut(grid.ny, J + 1, ny);
  return cam::GridWindow{i0, j0, i1 - i0, j1 - j0};
}

gbuf::Expected<TileSplit> SplitGrid(const gbuf::Grid& grid, int tilesX, int tilesY, double haloMm, double reachMm) {
  if (tilesX < 1 || tilesY < 1 || tilesX > grid.nx || tilesY > grid.ny)
    return Status(ErrorCode::kInvalidArgument, "--tiles " + std::to_string(tilesX) + "," + std::to_string(tilesY) +
                                                   ": each count must be in [1, the grid's samples along it] (" +
                                                   std::to_string(grid.nx) + " x " + std::to_string(grid.ny) + ")");
  if (!(haloMm >= reachMm))
    return Status(ErrorCode::kInvalidArgument, "a tile halo of " + gbuf::FormatFixed(haloMm, 6) +
                                                   " mm is less than the tool's reach (" + gbuf::FormatFixed(reachMm, 6) +
                                                   " mm): a tile's samples depend on every triangle within the reach");
  TileSplit s;
  s.grid = grid;
  s.nx = tilesX;
  s.ny = tilesY;
  s.haloMm = haloMm;
  return s;
}

bool FitsInOnePiece(const gbuf::Grid& grid, int64_t budgetBytes) {
  return static_cast<double>(grid.size()) * kClBytesPerSample + kClFixedBytes <= static_cast<double>(budgetBytes);
}

gbuf::Expected<TileSplit> SplitForBudget(const gbuf::Grid& grid, int64_t budgetBytes, double reachMm) {
  const double avail = static_cast<double>(budgetBytes - kClFixedBytes);
  // Strips of full width: rows·W·(strip + tile) bytes; narrower tiles where one row is too much.
  for (int tx = 1; tx <= grid.nx; tx = std::max(tx + 1, tx * 2)) {
    const double tileW = std::ceil(static_cast<double>(grid.nx) / tx);
    const double perRow = static_cast<double>(grid.nx) * kStripBytesPerSample + tileW * kClBytesPerSample;
    const double rows = std::floor(avail / perRow);
    if (rows >= std::min(16, grid.ny)) {
      const int ty = static_cast<int>(std::min<double>(grid.ny, std::ceil(grid.ny / std::max(1.0, rows - 1))));
      return SplitGrid(grid, tx, std::max(1, ty), reachMm, reachMm);
    }
    if (perRow - tileW * kClBytesPerSample > avail / 16) break;  // the strip alone is too wide
  }
  return Status(ErrorCode::kInvalidArgument, "--mem-limit " + std::to_string(budgetBytes >> 20) +
                                                 " MiB is too small for this map: a strip of 16 rows of " +
                                                 std::to_string(grid.nx) + " samples needs more");
}

double ClReachMm(const ClMapRequest& r) {
  const gbuf::Bbox3& bb = r.part->stats.bounds;
  const cam::Cutter tool = cam::WithReach(r.tool, bb.max.z() - r.floorZ, 5);
  double reach = tool.radius();
  if (tool.HasShank()) reach = std::max(reach, tool.shankRadius());
  if (tool.HasHolder()) reach = std::max(reach, 0.5 * tool.holderDiameterMm);
  return reach;
}

uint64_t SampleChecksum(int64_t index, double v) {
  auto mix = [](uint64_t z) {  // splitmix64's finalizer
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  return mix(bits ^ mix(static_cast<uint64_t>(index) + 0x9e3779b97f4a7c15ULL));
}

uint64_t MapChecksum(const gbuf::Raster<double>& map) {
  uint64_t sum = 0;
  for (int64_t k = 0; k < static_cast<int64_t>(map.values().size()); ++k) sum += SampleChecksum(k, map.values()[static_cast<size_t>(k)]);
  return sum;
}

namespace {

// The models of r, set up once for every tile.
struct Prepared {
  ExactMesh em;
  cam::Cutter tool;
  cam::Profile cut;
  std::optional<cam::ToolClModel> tm;
  ClTilesResult base;
};

gbuf::Expected<std::unique_ptr<Prepared>> Prepare(const ClMapRequest& r, const TileSplit& split) {
  if (!r.part) return Status(ErrorCode::kInvalidArgument, "no part");
  if (r.kind != cam::ClKind::kExact)
    return Status(ErrorCode::kInvalidArgument, std::string("tiles are computed for --cl exact only (this map is ") +
                                                   cam::ClKindName(r.kind) + "): its depth planes would round differently per tile");
  if (r.interval || r.oracle) return Status(ErrorCode::kInvalidArgument, "tiles: --interval and --oracle take the map in one piece");
  const double reach = ClReachMm(r);
  if (!(split.haloMm >= reach)) return SplitGrid(split.grid, split.nx, split.ny, split.haloMm, reach).status();
  auto P = std::make_unique<Prepared>();
  const gbuf::Bbox3& bb = r.part->stats.bounds;
  P->tool = cam::WithReach(r.tool, bb.max.z() - r.floorZ, 5);
  GBUF_RETURN_IF_ERROR(MakeExactMesh(*r.part, r.exactFn, P->em));
  cam::ClSource src;
  src.floorZ = r.floorZ;
  src.topZ = bb.max.z();
  src.mesh = P->em.mesh;
  src.meshDeltaMm = P->em.delta;
  auto tm = cam::MakeToolClModel(src, r.kind, P->tool, P->tool.profile);
  if (!tm) return tm.status();
  P->tm = std::move(*tm);
  P->cut = P->em.delta > 0 ? P->tool.profile.Offset(P->em.delta) : P->tool.profile;
  P->base.split = split;
  P->base.bound = P->tm->model().bound();
  P->base.shankRing = P->tm->shankRing;
  P->base.holderRing = P->tm->holderRing;
  P->base.zLo = std::numeric_limits<double>::infinity();
  P->base.zHi = -std::numeric_limits<double>::infinity();
  return P;
}

// Tile (I, J) as ComputeClMap computes those samples of the whole map: the cutter, then the rings.
gbuf::Raster<double> ComputeTile(Prepared& P, const ClMapRequest& r, const cam::GridWindow& w, ClTilesResult& acc) {
  cam::ExactOffsetStats st;
  gbuf::Raster<double> cl = cam::InverseOffsetExactWindow(*P.em.mesh, P.cut, r.grid, w, r.floorZ, &st);
  for (size_t k = 1; k < P.tm->parts.size(); ++k) {
    const gbuf::Raster<double> ring = P.tm->parts[k]->MapWindow(r.grid, w);
    for (size_t q = 0; q < cl.values().size(); ++q)
      if (ring.values()[q] > cl.values()[q]) {
        cl.values()[q] = ring.values()[q];
        ++acc.ringRaised;
      }
  }
  acc.stats.facets += st.facets, acc.stats.edges += st.edges, acc.stats.vertices += st.vertices;
  acc.stats.edgesSkipped += st.edgesSkipped, acc.stats.verticesSkipped += st.verticesSkipped;
  acc.stats.hidden += st.hidden, acc.stats.occluded += st.occluded;
  acc.stats.facetEvals += st.facetEvals, acc.stats.edgeEvals += st.edgeEvals, acc.stats.vertexEvals += st.vertexEvals;
  acc.stats.lanes = st.lanes;
  for (int j = 0; j < w.ny; ++j)
    for (int i = 0; i < w.nx; ++i) {
      const double v = cl.at(i, j);
      acc.zLo = std::min(acc.zLo, v);
      acc.zHi = std::max(acc.zHi, v);
      acc.checksum += SampleChecksum(r.grid.index(w.i0 + i, w.j0 + j), v);
    }
  ++acc.tilesComputed;
  return cl;
}

std::string Exact(double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

}  // namespace

gbuf::Expected<ClTilesResult> WriteClMapTiled(const ClMapRequest& r, const TileSplit& split, const std::string& outExr,
                                              const std::function<void(int, int)>& progress, gbuf::Progress* reporter) {
  auto P = Prepare(r, split);
  if (!P) return P.status();
  ClTilesResult acc = (*P)->base;
  auto w = gbuf::PlaneExrWriter::Open(outExr, r.grid, "cl");
  if (!w) return w.status();
  const int total = split.nx * split.ny;
  for (int J = split.ny - 1; J >= 0; --J) {  // the file's rows run from the highest y down
    const cam::GridWindow row = split.Window(0, J);
    gbuf::Raster<double> strip(r.grid.Sub(0, row.j0, r.grid.nx, row.ny), gbuf::Raster<double>::NoFill{});
    for (int I = 0; I < split.nx; ++I) {
      const cam::GridWindow win = split.Window(I, J);
      const gbuf::Raster<double> t = ComputeTile(**P, r, win, acc);
      for (int j = 0; j < win.ny; ++j) std::copy(t.row(j), t.row(j) + win.nx, strip.row(j) + win.i0);
      if (progress) progress(acc.tilesComputed, total);
      if (reporter) {
        reporter->Advance(acc.tilesComputed, total, "tiles");
        if (reporter->Cancelled())
          return Status(ErrorCode::kCancelled, "stopped by the user after " + std::to_string(acc.tilesComputed) + " of " +
                                                   std::to_string(total) + " tiles; " + outExr + " not written");
      }
    }
    GBUF_RETURN_IF_ERROR((*w)->WriteRows(row.j0, strip));
  }
  GBUF_RETURN_IF_ERROR((*w)->Close());
  return acc;
}

gbuf::Expected<ClTilesResult> WriteClMapTile(const ClMapRequest& r, const TileSplit& split, int I, int J,
                                             const std::string& outExr) {
  if (I < 0 || J < 0 || I >= split.nx || J >= split.ny)
    return Status(ErrorCode::kInvalidArgument, "--tile " + std::to_string(I) + "," + std::to_string(J) + " is outside --tiles " +
                                                   std::to_string(split.nx) + "," + std::to_string(split.ny) +
                                                   " (tiles are numbered from 0,0 at the lowest x and y)");
  auto P = Prepare(r, split);
  if (!P) return P.status();
  ClTilesResult acc = (*P)->base;
  const cam::GridWindow win = split.Window(I, J);
  const gbuf::Raster<double> t = ComputeTile(**P, r, win, acc);
  const gbuf::Grid& g = r.grid;
  auto w = gbuf::PlaneExrWriter::Open(outExr, t.grid(), "cl",
                                      {{"gbcam:tile", std::to_string(I) + "," + std::to_string(J)},
                                       {"gbcam:tiles", std::to_string(split.nx) + "," + std::to_string(split.ny)},
                                       {"gbcam:window", std::to_string(win.i0) + "," + std::to_string(win.j0) + "," +
                                                            std::to_string(win.nx) + "," + std::to_string(win.ny)},
                                       {"gbcam:whole_x0", Exact(g.x0)},
                                       {"gbcam:whole_y0", Exact(g.y0)},
                                       {"gbcam:whole_pitch", Exact(g.h)},
                                       {"gbcam:whole_size", std::to_string(g.nx) + "," + std::to_string(g.ny)}});
  if (!w) return w.status();
  GBUF_RETURN_IF_ERROR((*w)->WriteRows(0, t));
  GBUF_RETURN_IF_ERROR((*w)->Close());
  return acc;
}

namespace {

bool ParseInts(const std::string& s, int n, int* out) {
  const char* p = s.data();
  const char* end = s.data() + s.size();
  for (int k = 0; k < n; ++k) {
    auto [q, ec] = std::from_chars(p, end, out[k]);
    if (ec != std::errc()) return false;
    p = q;
    if (k + 1 < n) {
      if (p == end || *p != ',') return false;
      ++p;
    }
  }
  return p == end;
}

}  // namespace

gbuf::Expected<MergeResult> MergeClTiles(const std::vector<std::string>& tiles, const std::string& outExr) {
  if (tiles.empty()) return Status(ErrorCode::kInvalidArgument, "--merge: no tile files given");
  struct Tile {
    std::unique_ptr<gbuf::PlaneExrReader> in;
    cam::GridWindow win;
    std::string path;
  };
  std::map<std::pair<int, int>, Tile> byIndex;
  std::string wx0, wy0, wh, wsize;
  int tx = 0, ty = 0;
  for (const std::string& path : tiles) {
    auto in = gbuf::PlaneExrReader::Open(path, "cl");
    if (!in) return in.status();
    int ij[2], ts[2], win[4];
    if (!ParseInts((*in)->Attribute("gbcam:tile"), 2, ij) || !ParseInts((*in)->Attribute("gbcam:tiles"), 2, ts) ||
        !ParseInts((*in)->Attribute("gbcam:window"), 4, win))
      return Status(ErrorCode::kFileRead, "not a CL tile (no gbcam:tile, gbcam:tiles, gbcam:window): write tiles with gbcam cl --tile I,J --tiles NX,NY", {path});
    const std::string x0 = (*in)->Attribute("gbcam:whole_x0"), y0 = (*in)->Attribute("gbcam:whole_y0"),
                      h = (*in)->Attribute("gbcam:whole_pitch"), size = (*in)->Attribute("gbcam:whole_size");
    if (byIndex.empty()) {
      wx0 = x0, wy0 = y0, wh = h, wsize = size, tx = ts[0], ty = ts[1];
    } else if (x0 != wx0 || y0 != wy0 || h != wh || size != wsize || ts[0] != tx || ts[1] != ty) {
      return Status(ErrorCode::kInvalidArgument, "this tile belongs to another map or split than " + tiles.front(), {path});
    }
    if (win[2] != (*in)->grid().nx || win[3] != (*in)->grid().ny)
      return Status(ErrorCode::kFileRead, "the tile's window does not match its image size", {path});
    const auto key = std::make_pair(ij[0], ij[1]);
    if (byIndex.count(key))
      return Status(ErrorCode::kInvalidArgument, "tile " + std::to_string(ij[0]) + "," + std::to_string(ij[1]) + " given twice (also " + byIndex[key].path + ")", {path});
    byIndex[key] = Tile{std::move(*in), cam::GridWindow{win[0], win[1], win[2], win[3]}, path};
  }
  gbuf::Grid g;
  int size[2];
  if (!ParseInts(wsize, 2, size) || std::from_chars(wx0.data(), wx0.data() + wx0.size(), g.x0).ec != std::errc() ||
      std::from_chars(wy0.data(), wy0.data() + wy0.size(), g.y0).ec != std::errc() ||
      std::from_chars(wh.data(), wh.data() + wh.size(), g.h).ec != std::errc())
    return Status(ErrorCode::kFileRead, "the tile has no whole-map grid (gbcam:whole_*)", {tiles.front()});
  g.nx = size[0];
  g.ny = size[1];
  GBUF_RETURN_IF_ERROR(g.Validate());
  auto split = SplitGrid(g, tx, ty, 0, 0);
  if (!split) return split.status();
  for (int J = 0; J < ty; ++J)
    for (int I = 0; I < tx; ++I) {
      auto it = byIndex.find({I, J});
      if (it == byIndex.end())
        return Status(ErrorCode::kInvalidArgument, "--merge: tile " + std::to_string(I) + "," + std::to_string(J) + " of " +
                                                       std::to_string(tx) + "," + std::to_string(ty) + " is missing");
      const cam::GridWindow w = split->Window(I, J);
      const cam::GridWindow& f = it->second.win;
      if (w.i0 != f.i0 || w.j0 != f.j0 || w.nx != f.nx || w.ny != f.ny)
        return Status(ErrorCode::kFileRead, "the tile's window is not tile " + std::to_string(I) + "," + std::to_string(J) + " of its split", {it->second.path});
    }
  if (byIndex.size() != static_cast<size_t>(tx) * static_cast<size_t>(ty))
    return Status(ErrorCode::kInvalidArgument, "--merge: tiles outside the split " + std::to_string(tx) + "," + std::to_string(ty));
  auto w = gbuf::PlaneExrWriter::Open(outExr, g, "cl");
  if (!w) return w.status();
  std::vector<float> row(static_cast<size_t>(g.nx) * 2);
  for (int fr = 0; fr < g.ny; ++fr) {  // file row fr is grid row ny − 1 − fr
    const int j = g.ny - 1 - fr;
    int J = 0;
    while (split->Window(0, J).j0 + split->Window(0, J).ny <= j) ++J;
    for (int I = 0; I < tx; ++I) {
      Tile& t = byIndex[{I, J}];
      const int tileFileRow = t.win.ny - 1 - (j - t.win.j0);
      GBUF_RETURN_IF_ERROR(t.in->ReadRawRow(tileFileRow, row.data() + static_cast<size_t>(t.win.i0) * 2));
    }
    GBUF_RETURN_IF_ERROR((*w)->WriteRawRows(row.data(), 1));
  }
  GBUF_RETURN_IF_ERROR((*w)->Close());
  return MergeResult{g, tx, ty};
}

}  // namespace jobs
