// The SVG a drawing writes opens in headless Chromium (Debian's chromium, a test peer) and its
// rendering matches the PNG's lines: the dark pixels of Chromium's screenshot and of our own
// anti-aliased PNG (white fill, the same polylines) agree within one pixel, as a mismatch
// fraction. One render of one drawing (Chromium takes a few seconds to start).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "../chromium.h"
#include "../peers.h"
#include "gbuf/image_io.h"
#include "npr_parts.h"
#include "render/drawings.h"

namespace {

// Dark (luminance below half) pixels of an RGB image, rows from the top.
std::vector<uint8_t> DarkMask(const std::vector<uint8_t>& rgb, int w, int h) {
  std::vector<uint8_t> m(static_cast<size_t>(w) * h);
  for (size_t k = 0; k < m.size(); ++k) {
    const double y = 0.299 * rgb[3 * k] + 0.587 * rgb[3 * k + 1] + 0.114 * rgb[3 * k + 2];
    m[k] = y < 128;
  }
  return m;
}

// Pixels of `a` with no pixel of `b` within one pixel (Chebyshev).
int64_t Unmatched(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b, int w, int h) {
  int64_t n = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (!a[static_cast<size_t>(j) * w + i]) continue;
      bool near = false;
      for (int dj = -1; dj <= 1 && !near; ++dj)
        for (int di = -1; di <= 1 && !near; ++di) {
          const int x = i + di, y = j + dj;
          near = x >= 0 && y >= 0 && x < w && y < h && b[static_cast<size_t>(y) * w + x];
        }
      n += !near;
    }
  return n;
}

TEST(SvgInChromium, RenderingMatchesThePngLines) {
  const std::string chromium = GBCAM_CHROMIUM;
  nprtest::SamplePart part;
  std::string why;
  const std::string dir = testing::TempDir() + "/npr_svg";
  std::filesystem::create_directories(dir);
  if (chromium.empty() || !nprtest::LoadSample("gearwheel", GBCAM_STL_MODELS_DIR, GBCAM_OPENSCAD, PROJECT_SOURCE, dir, part, why)) {
    GBCAM_NEED_PEER(false, "chromium and the npm stl-models (scripts/setup.sh --test): " + why);
    return;
  }
  render::CameraSpec cam;
  auto view = render::FrameView(cam, part.bounds, 640);
  ASSERT_TRUE(view.ok());
  auto vb = render::RenderView({part.Object()}, *view);
  ASSERT_TRUE(vb.ok());
  render::NprStyle st;
  st.fill = render::Fill::kWhite;
  st.lines = *render::ParseLineKinds("profile,crease,boundary,contour");
  const render::Drawing d = render::DrawNpr(*vb, st);
  const std::string svg = dir + "/drawing.svg", png = dir + "/drawing.png", shot = dir + "/chromium.png";
  {
    std::ofstream f(svg);
    f << d.ToSvg();
  }
  ASSERT_TRUE(gbuf::WriteRgbPng(d.image, png).ok());
  std::filesystem::remove(shot);
  const std::string cmd = HeadlessChromium(chromium, dir + "/profile",
                                           "--screenshot=" + shot + " --window-size=" + std::to_string(d.width()) + "," +
                                               std::to_string(d.height()) + " file://" + svg) +
                          " >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::vector<uint8_t> a, b;
  int wa = 0, ha = 0, wb = 0, hb = 0;
  ASSERT_TRUE(ReadRgb(png, a, wa, ha));
  ASSERT_TRUE(ReadRgb(shot, b, wb, hb)) << shot;
  ASSERT_EQ(wa, wb);
  ASSERT_EQ(ha, hb);
  const std::vector<uint8_t> ma = DarkMask(a, wa, ha), mb = DarkMask(b, wb, hb);
  int64_t na = 0, nb = 0;
  for (uint8_t v : ma) na += v;
  for (uint8_t v : mb) nb += v;
  const int64_t miss = Unmatched(ma, mb, wa, ha) + Unmatched(mb, ma, wa, ha);
  const double frac = static_cast<double>(miss) / static_cast<double>(na + nb);
  std::printf("dark pixels: png %lld, chromium %lld, unmatched within 1 px %lld (%.3f%%)\n", static_cast<long long>(na),
              static_cast<long long>(nb), static_cast<long long>(miss), 100 * frac);
  EXPECT_GT(na, 2000);
  // Both rasterize the same polylines with round caps and joins; their anti-aliasing differs
  // (a 1-pixel coverage ramp here, Skia's analytic coverage there), which moves the half-dark
  // boundary of a stroke by under a pixel: 2% leaves room for dash phases and joins.
  EXPECT_LT(frac, 0.02);
  EXPECT_NEAR(static_cast<double>(nb), static_cast<double>(na), 0.15 * na);
}

}  // namespace
