// Image I/O: float EXR planes round-trip exactly (values representable in float), 16-bit PNG
// depth maps hold the documented linear code values, and writes are atomic.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <filesystem>

#include "gbuf/image_io.h"

namespace {
std::string Temp(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "gbcam-image-io-test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}
}  // namespace

TEST(ImageIo, ExrPlaneRoundTripsWithItsGrid) {
  const gbuf::Grid g{12.5, -3.25, 0.125, 37, 21};
  gbuf::Raster<double> r(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) r.at(i, j) = (i % 5 == 0) ? gbuf::kNoHit : 0.25 * i - 0.5 * j;
  const std::string path = Temp("plane.exr");
  ASSERT_TRUE(gbuf::WritePlaneExr(r, "cl", path).ok());
  auto back = gbuf::ReadPlaneExr(path, "cl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->grid().x0, g.x0);
  EXPECT_EQ(back->grid().y0, g.y0);
  EXPECT_EQ(back->grid().h, g.h);
  ASSERT_EQ(back->nx(), g.nx);
  ASSERT_EQ(back->ny(), g.ny);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) EXPECT_EQ(back->at(i, j), r.at(i, j)) << i << "," << j;
  EXPECT_FALSE(gbuf::ReadPlaneExr(path, "nope").ok());
}

TEST(ImageIo, DepthPngIsSixteenBitLinearWithYUp) {
  const gbuf::Grid g{0, 0, 1, 3, 2};
  gbuf::Raster<double> z(g, gbuf::kNoHit);
  z.at(0, 0) = 10;  // lowest → 1
  z.at(2, 1) = 20;  // highest → 65535
  z.at(1, 0) = 15;
  const std::string path = Temp("depth.png");
  ASSERT_TRUE(gbuf::WriteDepthPng16(z, 10, 20, gbuf::kNoHit, path).ok());
  auto in = OIIO::ImageInput::open(path);
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT16);
  std::vector<uint16_t> px(6);
  ASSERT_TRUE(in->read_image(0, 0, 0, 1, OIIO::TypeDesc::UINT16, px.data()));
  // File row 0 is y = 1 (top of the picture).
  EXPECT_EQ(px[2], 65535);     // (2, 1)
  EXPECT_EQ(px[3], 1);         // (0, 0)
  EXPECT_EQ(px[4], 32768);     // (1, 0): 1 + round(0.5 · 65534)
  EXPECT_EQ(px[0], 0);         // no hit
}

TEST(ImageIo, FailedWriteLeavesNothingBehind) {
  gbuf::Raster<double> z(gbuf::Grid{0, 0, 1, 2, 2}, 1.0);
  const gbuf::Status s = gbuf::WritePlaneExr(z, "z", "/nonexistent-dir/x.exr");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), gbuf::ErrorCode::kFileWrite);
  EXPECT_FALSE(std::filesystem::exists("/nonexistent-dir"));
}
