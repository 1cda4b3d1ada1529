// gbcam preview and the drawings of mill runs, as a user runs them: PNG and SVG of a part from any
// view, a job's part, a program drawn over the part, one-line errors with a non-zero exit for bad
// input; a mill run writes its drawings and lists them in report.json.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../peers.h"

#include "cli_util.h"

namespace fs = std::filesystem;

namespace {

using clitest::Result;
using clitest::Slurp;

Result Gbcam(const std::string& args) { return clitest::Run(args, GBCAM_BIN, "gbcam-preview-test"); }

fs::path Dir(const std::string& name) { return clitest::TempDir("gbcam-preview-test", name); }

struct Image {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  int64_t Count(bool (*pred)(const uint8_t*)) const {
    int64_t n = 0;
    for (size_t k = 0; k + 2 < rgb.size(); k += 3) n += pred(&rgb[k]);
    return n;
  }
};

bool Read(const std::string& path, Image& im) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return false;
  const auto& s = in->spec();
  im.w = s.width, im.h = s.height;
  std::vector<uint8_t> all(static_cast<size_t>(im.w) * im.h * s.nchannels);
  if (!in->read_image(0, 0, 0, s.nchannels, OIIO::TypeDesc::UINT8, all.data())) return false;
  im.rgb.clear();
  for (size_t k = 0; k < static_cast<size_t>(im.w) * im.h; ++k)
    for (int c = 0; c < 3; ++c) im.rgb.push_back(all[k * s.nchannels + std::min(c, s.nchannels - 1)]);
  return true;
}

bool Dark(const uint8_t* p) { return p[0] < 80 && p[1] < 80 && p[2] < 80; }
bool Blueish(const uint8_t* p) { return p[2] > p[0] + 40; }
bool Orange(const uint8_t* p) { return p[0] > 200 && p[1] > 100 && p[1] < 180 && p[2] < 60; }

// The pocket plate (a CSG part in TOML), after the subcommand.
std::string Pocket() { return "preview " + std::string(PROJECT_SOURCE) + "/samples/csg/pocket.toml"; }

TEST(Preview, WritesPngAndSvgOfAPartFromAnyView) {
  const fs::path d = Dir("views");
  for (const char* view : {"iso", "top", "front", "side", "camera:120,-90,80,20,15,0,35"}) {
    const std::string png = (d / (std::string("p-") + std::to_string(std::hash<std::string>{}(view)) + ".png")).string();
    const Result r = Gbcam(Pocket() + " --view " + view + " --width 400 --height 300 --out " + png);
    ASSERT_EQ(r.rc, 0) << view << ": " << r.err;
    EXPECT_NE(r.out.find("lines"), std::string::npos) << r.out;
    Image im;
    ASSERT_TRUE(Read(png, im)) << png;
    EXPECT_EQ(im.w, 400);
    EXPECT_EQ(im.h, 300);
    EXPECT_GT(im.Count(Dark), 300) << view;  // the profile lines
  }
  const std::string svg = (d / "p.svg").string();
  const Result r = Gbcam(Pocket() + " --lines profile,crease,contour,hatch --fov 30 --line-style profile=3:1a1a80 --out " + svg);
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::string text = Slurp(svg);
  EXPECT_EQ(text.rfind("<?xml", 0), 0u);
  for (const char* g : {"<g id=\"profile\"", "<g id=\"crease\"", "<g id=\"contour\"", "<g id=\"hatch\""})
    EXPECT_NE(text.find(g), std::string::npos) << g;
  EXPECT_NE(r.out.find("perspective 30 deg"), std::string::npos) << r.out;
  EXPECT_NE(text.find("<g id=\"profile\" fill=\"none\" stroke=\"#1a1a80\" stroke-width=\"3.00\""), std::string::npos);
}

TEST(Preview, DrawsAJobsPartAndAProgramOverIt) {
  const fs::path d = Dir("job");
  const std::string job = std::string(PROJECT_SOURCE) + "/samples/bracket/job.toml";
  Result r = Gbcam("preview " + job + " --out " + (d / "job.png").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("job "), std::string::npos) << r.out;
  const std::string prog = std::string(PROJECT_SOURCE) + "/samples/programs/pocket.ngc";
  r = Gbcam(Pocket() + " --program " + prog + " --out " + (d / "prog.svg").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::string text = Slurp((d / "prog.svg").string());
  EXPECT_NE(text.find("<g id=\"path-cut\""), std::string::npos);
  EXPECT_NE(text.find("<g id=\"path-rapid"), std::string::npos);
}

TEST(Preview, BadInputIsAOneLineErrorAndWritesNothing) {
  const fs::path d = Dir("bad");
  const std::string out = (d / "x.png").string();
  struct Bad {
    std::string args, says;
  };
  for (const Bad& b : {Bad{Pocket() + " --view diagonal --out " + out, "unknown view 'diagonal'"},
                       Bad{Pocket() + " --view camera:1,2,3 --out " + out, "expected camera:"},
                       Bad{Pocket() + " --lines profile,outline --out " + out, "unknown line kind 'outline'"},
                       Bad{Pocket() + " --fill glossy --out " + out, "--fill"},
                       Bad{Pocket() + " --fov 180 --out " + out, "field of view"},
                       Bad{Pocket() + " --width 3 --out " + out, "picture size"},
                       Bad{Pocket() + " --style oil --out " + out, "--style must be 'npr' or 'photo', got 'oil'"},
                       Bad{Pocket() + " --line-style profile=wide --out " + out, "width 'wide'"},
                       Bad{Pocket() + " --out " + (d / "x.jpg").string(), ".png or .svg"},
                       Bad{"preview " + (d / "missing.stl").string() + " --out " + out, "missing.stl"},
                       Bad{Pocket() + " --program " + (d / "none.ngc").string() + " --out " + out, "none.ngc"}}) {
    const Result r = Gbcam(b.args);
    EXPECT_EQ(r.rc, 1) << b.args;
    EXPECT_NE(r.err.find(b.says), std::string::npos) << b.args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(Gbcam("preview --help").rc, 0);
}

// A mill run writes the line drawing (PNG and SVG), the contour map, the deviation drawing with
// the tool path, the machined surface from the iso view and the setup sheet, and report.json
// lists each; the deviation drawing shows deviation colours and the path's plunges.
TEST(MillDrawings, AMillRunWritesAndListsItsDrawings) {
  const fs::path d = Dir("mill");
  const Result r = Gbcam("mill " + std::string(PROJECT_SOURCE) + "/samples/csg/pocket.toml --tool ball:6 --pitch 0.4 --stepover 2 --out " + d.string());
  ASSERT_TRUE(r.rc == 0 || r.rc == 3) << r.err;
  const auto report = nlohmann::json::parse(Slurp((d / "report.json").string()));
  for (const char* role : {"drawing_part_iso_png", "drawing_part_iso_svg", "drawing_contours_png", "drawing_deviation_png",
                           "drawing_machined_iso_png", "sheet_png"}) {
    ASSERT_TRUE(report["outputs"].contains(role)) << role << "\n" << report["outputs"].dump();
    EXPECT_TRUE(fs::exists(report["outputs"][role].get<std::string>())) << role;
  }
  Image dev;
  ASSERT_TRUE(Read((d / "drawing-deviation.png").string(), dev));
  EXPECT_GT(dev.Count(Blueish), dev.w * dev.h / 20);  // material left in blue
  Image sheet;
  ASSERT_TRUE(Read((d / "sheet.png").string(), sheet));
  EXPECT_GT(sheet.Count(Orange), 20);  // the plunges
  EXPECT_GT(sheet.Count(Dark), 2000);  // lines and text
}

}  // namespace
