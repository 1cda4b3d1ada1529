// The CL map in tiles (jobs/cl_tiles.h) against the same map in one piece (jobs::ComputeClMap, one
// call of the exact inverse offset on the whole grid): equal to the last bit — the reference is the
// untiled computation, which shares the kernel but not the windowing (coordinates from the whole
// grid, ranges shifted, triangles cut to each tile's reach). Tolerance: none (bitwise), because
// the claim is identity, not closeness. The exact offset itself is held to the per-point oracle in
// tests/cam/exact_offset_test.cpp.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "gbuf/image_io.h"
#include "jobs/cl_map.h"
#include "jobs/cl_tiles.h"
#include "jobs/job.h"
#include "jobs/part.h"
#include "jobs/tool_library.h"

namespace {

namespace fs = std::filesystem;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// The gearwheel of npm stl-models (closed, flat faces and vertical walls), scaled to 30 mm: walls,
// plateaus and teeth give facet, edge and vertex contacts and ring borders in every tile.
jobs::Part Gear() {
  jobs::PartRef ref;
  ref.fitMm = 30;
  auto p = jobs::LoadPart(std::string(GBCAM_STL_MODELS_DIR) + "/objects/gearwheel.bin.stl", ref.Placement(), true, std::nan(""));
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  return std::move(*p);
}

jobs::ClMapRequest Request(const jobs::Part& part, const char* tool, double pitch) {
  jobs::ClMapRequest r;
  r.part = &part;
  auto t = jobs::ResolveTool(tool, nullptr);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  r.tool = *t;
  const gbuf::Bbox3& bb = part.stats.bounds;
  r.floorZ = bb.min.z();
  // A margin beyond the part (samples where only the rim of the tool reaches) and an origin that
  // is no multiple of the pitch, so tile origins round differently from the whole grid's.
  r.grid = gbuf::Grid::Covering(bb.min.x() - 0.123, bb.min.y() - 0.077, bb.max.x() + 1, bb.max.y() + 1, pitch, 2.0);
  r.grid.x0 += 0.0137;
  return r;
}

std::string Tmp(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gbcam_tiles_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return (d / name).string();
}

class ClTiles : public ::testing::TestWithParam<const char*> {};

TEST_P(ClTiles, EveryTileSplitEqualsTheMapInOnePiece) {
  const jobs::Part part = Gear();
  const jobs::ClMapRequest r = Request(part, GetParam(), 0.19);
  auto one = jobs::ComputeClMap(r);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  const gbuf::Raster<double>& whole = one->cl;
  const double reach = jobs::ClReachMm(r);
  // Splits from one tile to tiles narrower than the tool (several tiles within one footprint) and
  // uneven ones.
  for (auto [tx, ty] : {std::pair{1, 1}, {2, 3}, {7, 5}, {13, 1}, {1, 11}, {40, 29}}) {
    auto split = jobs::SplitGrid(r.grid, tx, ty, reach, reach);
    ASSERT_TRUE(split.ok()) << split.status().ToString();
    const std::string out = Tmp(std::string("tiled_") + std::to_string(tx) + "x" + std::to_string(ty) + ".exr");
    auto res = jobs::WriteClMapTiled(r, *split, out);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    EXPECT_EQ(res->tilesComputed, tx * ty);
    EXPECT_EQ(res->checksum, jobs::MapChecksum(whole)) << tx << "x" << ty;
    // Sample by sample, through the kernel's window directly (the checksum could hide nothing, but
    // name the first sample that differs).
    int bad = 0;
    for (int J = 0; J < ty && bad < 3; ++J)
      for (int I = 0; I < tx && bad < 3; ++I) {
        const cam::GridWindow w = split->Window(I, J);
        const cam::Cutter tool = cam::WithReach(r.tool, part.stats.bounds.max.z() - r.floorZ, 5);
        const gbuf::Raster<double> t = cam::InverseOffsetExactWindow(part.mesh, tool.profile, r.grid, w, r.floorZ);
        for (int j = 0; j < w.ny; ++j)
          for (int i = 0; i < w.nx; ++i)
            if (!SameBits(t.at(i, j), whole.at(w.i0 + i, w.j0 + j)) && bad++ < 3)
              ADD_FAILURE() << GetParam() << " " << tx << "x" << ty << " sample " << w.i0 + i << "," << w.j0 + j << ": "
                            << t.at(i, j) << " vs " << whole.at(w.i0 + i, w.j0 + j);
      }
    // The file written strip by strip reads back as the one-piece map's file.
    const std::string ref = Tmp("one.exr");
    ASSERT_TRUE(gbuf::WritePlaneExr(whole, "cl", ref).ok());
    auto a = gbuf::ReadPlaneExr(out, "cl"), b = gbuf::ReadPlaneExr(ref, "cl");
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->values().size(), b->values().size());
    EXPECT_EQ(a->grid().x0, b->grid().x0);
    EXPECT_EQ(a->grid().y0, b->grid().y0);
    for (size_t k = 0; k < a->values().size(); ++k)
      if (!SameBits(a->values()[k], b->values()[k])) {
        ADD_FAILURE() << "file sample " << k << " differs";
        break;
      }
  }
}

TEST_P(ClTiles, TileJobsMergedEqualTheMapInOnePiece) {
  const jobs::Part part = Gear();
  const jobs::ClMapRequest r = Request(part, GetParam(), 0.23);
  auto one = jobs::ComputeClMap(r);
  ASSERT_TRUE(one.ok());
  const std::string ref = Tmp("merge_ref.exr");
  ASSERT_TRUE(gbuf::WritePlaneExr(one->cl, "cl", ref).ok());
  const double reach = jobs::ClReachMm(r);
  auto split = jobs::SplitGrid(r.grid, 3, 4, reach + 1, reach);
  ASSERT_TRUE(split.ok());
  std::vector<std::string> files;
  uint64_t sum = 0;
  for (int J = 3; J >= 0; --J)  // any order
    for (int I = 0; I < 3; ++I) {
      files.push_back(Tmp("tile_" + std::to_string(I) + "_" + std::to_string(J) + ".exr"));
      auto t = jobs::WriteClMapTile(r, *split, I, J, files.back());
      ASSERT_TRUE(t.ok()) << t.status().ToString();
      sum += t->checksum;
    }
  EXPECT_EQ(sum, jobs::MapChecksum(one->cl));
  const std::string merged = Tmp("merged.exr");
  auto m = jobs::MergeClTiles(files, merged);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  auto a = gbuf::ReadPlaneExr(merged, "cl"), b = gbuf::ReadPlaneExr(ref, "cl");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->grid().x0, b->grid().x0);
  EXPECT_EQ(a->grid().nx, b->grid().nx);
  ASSERT_EQ(a->values().size(), b->values().size());
  for (size_t k = 0; k < a->values().size(); ++k)
    if (!SameBits(a->values()[k], b->values()[k])) {
      ADD_FAILURE() << "merged sample " << k << " differs";
      break;
    }
  // A missing tile and a tile given twice are refused, naming it.
  std::vector<std::string> missing(files.begin() + 1, files.end());
  auto e1 = jobs::MergeClTiles(missing, Tmp("bad.exr"));
  ASSERT_FALSE(e1.ok());
  EXPECT_NE(e1.status().message().find("missing"), std::string::npos) << e1.status().ToString();
  std::vector<std::string> twice = files;
  twice.push_back(files.front());
  auto e2 = jobs::MergeClTiles(twice, Tmp("bad.exr"));
  ASSERT_FALSE(e2.ok());
  EXPECT_NE(e2.status().message().find("twice"), std::string::npos);
  EXPECT_FALSE(fs::exists(Tmp("bad.exr")));  // nothing written on failure
}

INSTANTIATE_TEST_SUITE_P(Tools, ClTiles, ::testing::Values("ball:6", "flat:4", "bull:6:1"),
                         [](const auto& info) { return std::string(info.param).substr(0, std::string(info.param).find(':')); });

TEST(ClTilesInput, BadValuesAreClearErrorsNamingThem) {
  auto m = jobs::ParseMemSize("12Q");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("--mem-limit"), std::string::npos);
  EXPECT_NE(m.status().message().find("12Q"), std::string::npos);
  EXPECT_FALSE(jobs::ParseMemSize("-5M").ok());
  EXPECT_FALSE(jobs::ParseMemSize("").ok());
  EXPECT_EQ(*jobs::ParseMemSize("256M"), int64_t{256} << 20);
  EXPECT_EQ(*jobs::ParseMemSize("2G"), int64_t{2} << 30);
  EXPECT_EQ(*jobs::ParseMemSize("1000"), 1000);

  const gbuf::Grid g = gbuf::Grid::FromSampleOrigin(0, 0, 0.1, 50, 40);
  auto s0 = jobs::SplitGrid(g, 0, 2, 3, 3);
  ASSERT_FALSE(s0.ok());
  EXPECT_NE(s0.status().message().find("--tiles"), std::string::npos);
  EXPECT_FALSE(jobs::SplitGrid(g, 51, 1, 3, 3).ok());  // more tiles than columns
  // A halo smaller than the tool's reach is refused.
  auto sh = jobs::SplitGrid(g, 2, 2, 2.9, 3);
  ASSERT_FALSE(sh.ok());
  EXPECT_NE(sh.status().message().find("halo"), std::string::npos);
  // A budget too small for one strip.
  auto sb = jobs::SplitForBudget(gbuf::Grid::FromSampleOrigin(0, 0, 0.01, 100000, 100), int64_t{65} << 20, 3);
  ASSERT_FALSE(sb.ok());
  EXPECT_NE(sb.status().message().find("--mem-limit"), std::string::npos);
  // A tile outside its split.
  const jobs::Part part = Gear();
  const jobs::ClMapRequest r = Request(part, "ball:6", 0.5);
  auto split = jobs::SplitGrid(r.grid, 2, 2, jobs::ClReachMm(r), jobs::ClReachMm(r));
  ASSERT_TRUE(split.ok());
  auto t = jobs::WriteClMapTile(r, *split, 2, 0, Tmp("never.exr"));
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("--tile 2,0"), std::string::npos);
  // A budget split holds what it promises: the tiles of each strip and a strip fit.
  auto sp = jobs::SplitForBudget(gbuf::Grid::FromSampleOrigin(0, 0, 0.01, 10001, 7751), int64_t{256} << 20, 3);
  ASSERT_TRUE(sp.ok()) << sp.status().ToString();
  const cam::GridWindow w = sp->Window(0, 0);
  EXPECT_LE(static_cast<int64_t>(w.nx) * w.ny * jobs::kClBytesPerSample + int64_t{10001} * w.ny * jobs::kStripBytesPerSample +
                jobs::kClFixedBytes,
            int64_t{256} << 20);
}

}  // namespace
