// gbcam render and gbcam preview --style photo, run as a user runs them (issue 21): the sample
// scenes render, every output format is written, bad input is one line and a non-zero exit,
// and the Monte Carlo mode of the command converges to the exact one.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "render/image_io.h"

#include "cli_util.h"

namespace fs = std::filesystem;

namespace {

using clitest::Result;
using clitest::Slurp;

Result Gbcam(const std::string& args) { return clitest::Run(args, GBCAM_BIN, "gbcam-render-cli"); }

fs::path TempDir(const std::string& name) { return clitest::TempDir("gbcam-render-cli", name); }

const std::string kSamples = std::string(PROJECT_SOURCE) + "/samples/render/";

TEST(RenderCli, SampleScenesRenderInEveryFormat) {
  const fs::path d = TempDir("formats");
  for (const char* scene : {"bracket-panel", "bracket-tube", "bracket-point"}) {
    // A small copy of each sample (resolution and aa overridden) keeps the test cheap.
    const Result r = Gbcam("render " + kSamples + scene + ".toml --aa 1 --out " + (d / (std::string(scene) + ".exr")).string() +
                           " --out " + (d / (std::string(scene) + ".png")).string() + " --out " + (d / (std::string(scene) + ".pfm")).string());
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("render 480 x 360"), std::string::npos) << r.out;
    auto exr = render::ReadImage((d / (std::string(scene) + ".exr")).string());
    auto pfm = render::ReadImage((d / (std::string(scene) + ".pfm")).string());
    ASSERT_TRUE(exr.ok() && pfm.ok());
    EXPECT_EQ(exr->rgb, pfm->rgb);  // both hold the same linear float radiance
    // The PNG is the EXR tone-mapped (exposure 0): check a few pixels against ToneMap8.
    auto png = render::ReadImage((d / (std::string(scene) + ".png")).string());
    ASSERT_TRUE(png.ok());
    double lit = 0;
    for (size_t k = 0; k < exr->rgb.size(); k += 997) {
      EXPECT_NEAR(png->rgb[k] * 255.0, render::ToneMap8(exr->rgb[k], 0), 0.51) << scene << " " << k;
      lit = std::max(lit, static_cast<double>(exr->rgb[k]));
    }
    EXPECT_GT(lit, 0.3) << scene;
  }
  fs::remove_all(d);
}

TEST(RenderCli, MonteCarloModeConvergesToExact) {
  // The same scene at 64 × 48 by the command: exact, then mc:1024; mean absolute difference over
  // the picture below 1% of its mean (stratified sampling error ~0.2% at 1024 samples).
  const fs::path d = TempDir("mc");
  const std::string scene = (d / "s.toml").string();
  {
    std::ifstream in(kSamples + "bracket-panel.toml");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string t = ss.str();
    t.replace(t.find("resolution = [480, 360]"), 23, "resolution = [64, 48]");
    t.replace(t.find("mesh = \"../bracket/bracket.toml\""), 32, "mesh = \"" + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml\"");
    std::ofstream out(scene);
    out << t;
  }
  ASSERT_EQ(Gbcam("render " + scene + " --out " + (d / "exact.exr").string()).rc, 0);
  const Result mc = Gbcam("render " + scene + " --mode mc:1024 --out " + (d / "mc.exr").string());
  ASSERT_EQ(mc.rc, 0) << mc.err;
  EXPECT_NE(mc.out.find("monte carlo 1024 samples"), std::string::npos);
  auto a = render::ReadImage((d / "exact.exr").string());
  auto b = render::ReadImage((d / "mc.exr").string());
  ASSERT_TRUE(a.ok() && b.ok());
  double diff = 0, mean = 0;
  for (size_t k = 0; k < a->rgb.size(); ++k) {
    diff += std::fabs(a->rgb[k] - b->rgb[k]);
    mean += a->rgb[k];
  }
  EXPECT_LT(diff, 0.01 * mean);
  fs::remove_all(d);
}

TEST(RenderCli, PreviewOfAPartAndOfAStock) {
  const fs::path d = TempDir("preview");
  const Result r = Gbcam("preview " + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml --style photo --size 96x72 --aa 1 --out " +
                         (d / "p.png").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_TRUE(fs::exists(d / "p.png"));
  for (const char* light : {"tube", "point"}) {
    const Result t = Gbcam("preview " + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml --style photo --light " + light +
                           " --size 48x36 --aa 1 --out " + (d / "t.exr").string());
    EXPECT_EQ(t.rc, 0) << t.err;
  }
  // A stock height field as `mill` and `verify` save it (`stock` plane of an EXR).
  const Result g = Gbcam("verify " + std::string(PROJECT_SOURCE) + "/samples/programs/pocket.ngc --stock box:0,0,0,50,40,10 --tool flat:6 --pitch 0.5 --out " +
                         (d / "v").string());
  ASSERT_EQ(g.rc, 0) << g.err;
  const Result s = Gbcam("preview " + (d / "v" / "stock.exr").string() + " --style photo --size 64x48 --aa 1 --out " + (d / "s.png").string());
  EXPECT_EQ(s.rc, 0) << s.err;
  EXPECT_TRUE(fs::exists(d / "s.png"));
  fs::remove_all(d);
}

TEST(RenderCli, BadInputIsOneLineAndNonZero) {
  const fs::path d = TempDir("bad");
  const std::string scene = (d / "bad.toml").string();
  {
    std::ofstream f(scene);
    f << "[camera]\neye = [0, 0, 1]\ntarget = [0, 0, 0]\nfov_deg = 30\nresolution = [4, 4]\nbogus = 1\n";
  }
  Result r = Gbcam("render " + scene + " --out " + (d / "x.png").string());
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("bad.toml:6:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unknown key 'bogus'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(d / "x.png"));
  r = Gbcam("render " + kSamples + "bracket-point.toml --out " + (d / "x.bmp").string());
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find(".exr, .pfm or .png"), std::string::npos) << r.err;
  r = Gbcam("render " + kSamples + "bracket-point.toml --mode mc:zero --out " + (d / "x.png").string());
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("mc:N"), std::string::npos) << r.err;
  r = Gbcam("render " + (d / "missing.toml").string() + " --out " + (d / "x.png").string());
  EXPECT_EQ(r.rc, 1);
  r = Gbcam("preview " + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml --style sketch --out " + (d / "x.png").string());
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--style"), std::string::npos) << r.err;
  r = Gbcam("preview " + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml --size 10 --out " + (d / "x.png").string());
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--size"), std::string::npos) << r.err;
  EXPECT_EQ(Gbcam("render --help").rc, 0);
  EXPECT_EQ(Gbcam("preview --help").rc, 0);
  fs::remove_all(d);
}

}  // namespace

namespace {

// The textured sample (issue 22) at 96 x 72, its paths made absolute, in a temporary folder.
std::string SmallTexturedScene(const fs::path& d) {
  std::string t = Slurp(kSamples + "bracket-textured.toml");
  t.replace(t.find("resolution = [480, 360]"), 23, "resolution = [96, 72]");
  t.replace(t.find("mesh = \"../bracket/bracket.toml\""), 32, "mesh = \"" + std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml\"");
  t.replace(t.find("texture = \"checker.png\""), 23, "texture = \"" + kSamples + "checker.png\"");
  const std::string scene = (d / "t.toml").string();
  std::ofstream(scene) << t;
  return scene;
}

}  // namespace

TEST(RenderCli, AntiAliasExactOrSupersampledAndZoomFromTheBuffer) {
  const fs::path d = TempDir("aa");
  const std::string scene = SmallTexturedScene(d);
  const Result ex = Gbcam("render " + scene + " --aa exact --out " + (d / "exact.exr").string());
  ASSERT_EQ(ex.rc, 0) << ex.err;
  EXPECT_NE(ex.out.find("exact coverage (cross scan buffer, box filter)"), std::string::npos) << ex.out;
  EXPECT_NE(ex.out.find("two-pass shadows"), std::string::npos) << ex.out;
  const Result ss = Gbcam("render " + scene + " --aa ss:16 --out " + (d / "ss.exr").string());
  ASSERT_EQ(ss.rc, 0) << ss.err;
  EXPECT_NE(ss.out.find("16 sub-samples per pixel"), std::string::npos) << ss.out;
  auto a = render::ReadImage((d / "exact.exr").string());
  auto b = render::ReadImage((d / "ss.exr").string());
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->rgb.size(), b->rgb.size());
  double diff = 0, mean = 0;
  for (size_t k = 0; k < a->rgb.size(); ++k) {
    diff += std::fabs(a->rgb[k] - b->rgb[k]);
    mean += a->rgb[k];
  }
  // 4 x 4 point samples misplace coverage on every edge and texel boundary (the floor's far
  // checker has several texels a pixel): a few % of the mean; a wrong texture, shadow or
  // coverage in either path would be tens of %. Measured: 1.45e-2.
  std::printf("[exact vs ss:16] mean |diff| %.3g of the mean\n", diff / mean);
  EXPECT_LT(diff, 0.05 * mean);
  // A window re-rendered at 2x from the buffer: its size, and its mean close to the same window
  // of the 1x picture (the box filter's averages of the finer pixels are the coarse pixels).
  const Result z = Gbcam("render " + scene + " --zoom 2 --crop 10,8,40,30 --out " + (d / "zoom.exr").string());
  ASSERT_EQ(z.rc, 0) << z.err;
  EXPECT_NE(z.out.find("re-rendered from the buffer"), std::string::npos) << z.out;
  auto zi = render::ReadImage((d / "zoom.exr").string());
  ASSERT_TRUE(zi.ok());
  ASSERT_EQ(zi->width, 80);
  ASSERT_EQ(zi->height, 60);
  double zs = 0, cs = 0;
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) cs += a->at(10 + x, 8 + y)[1];
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) zs += zi->at(x, y)[1] / 4;
  // Only the shading points differ (one per fragment at each scale): well under 1%.
  EXPECT_NEAR(zs, cs, 0.01 * cs);
  // Bad input: one line naming the value, exit 1, nothing written.
  const Result bad = Gbcam("render " + scene + " --aa ss:15 --out " + (d / "bad.png").string());
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.err.find("ss:15"), std::string::npos) << bad.err;
  const Result badZoom = Gbcam("render " + scene + " --aa ss:16 --zoom 2 --out " + (d / "bad.png").string());
  EXPECT_EQ(badZoom.rc, 1);
  EXPECT_NE(badZoom.err.find("--aa exact"), std::string::npos) << badZoom.err;
  EXPECT_FALSE(fs::exists(d / "bad.png"));
  fs::remove_all(d);
}
