// Line pixels against object-space ground truth (issue 20's acceptance): on three sample parts,
// from an isometric and a top view, the thinned profile, crease and boundary pixels score
// precision and recall of at least 0.9 within one pixel against the mesh's visible silhouette,
// crease and border edges (npr_oracle.h: its own projection and ray casting, no render/ code).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "../peers.h"
#include "gbuf/image_io.h"
#include "npr_oracle.h"
#include "npr_parts.h"
#include "render/lines.h"
#include "render/npr.h"
#include "render/view.h"

namespace {

using render::LineKind;

struct Case {
  const char* part;
  render::ViewKind view;
};

std::string Tmp() { return testing::TempDir() + "/npr_parts"; }

class GroundTruth : public testing::TestWithParam<Case> {};

// Writes what was compared (ground truth red, lines black, both green) for a failing case.
void WriteArtifact(const std::vector<uint8_t>& lines, const std::vector<uint8_t>& truth, const gbuf::Grid& g,
                   const std::string& path) {
  gbuf::Raster<gbuf::Rgb8> img(g, {255, 255, 255});
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const size_t k = static_cast<size_t>(j) * g.nx + i;
      if (lines[k] && truth[k]) img.at(i, j) = {0, 160, 0};
      else if (lines[k]) img.at(i, j) = {0, 0, 0};
      else if (truth[k]) img.at(i, j) = {230, 0, 0};
    }
  (void)gbuf::WriteRgbPng(img, path);
}

TEST_P(GroundTruth, LinePixelsMatchVisibleEdgesWithinOnePixel) {
  const Case c = GetParam();
  nprtest::SamplePart part;
  std::string why;
  const bool ok = nprtest::LoadSample(c.part, GBCAM_STL_MODELS_DIR, GBCAM_OPENSCAD, PROJECT_SOURCE, Tmp(), part, why);
  if (!ok) {
    GBCAM_NEED_PEER(false, why);
    return;
  }
  render::CameraSpec cam;
  cam.kind = c.view;
  // 800 pixels wide: a gear tooth is ~20 pixels across, a bracket hole ~40.
  auto view = render::FrameView(cam, part.bounds, 800);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  render::ViewOptions vo;
  render::EdgeParams ep;  // crease angle 30°: the same threshold for the ground truth below
  vo.smoothAngleDeg = ep.creaseAngleDeg;
  auto vb = render::RenderView({part.Object()}, *view, vo);
  ASSERT_TRUE(vb.ok()) << vb.status().ToString();
  const render::EdgeMaps edges = render::DetectEdges(*vb, ep);
  const uint8_t kinds = render::Bit(LineKind::kProfile) | render::Bit(LineKind::kCrease) | render::Bit(LineKind::kBoundary);
  const gbuf::Raster<uint8_t> thin = render::ThinLinePixels(edges.lines, kinds);
  std::vector<uint8_t> lines(thin.values().begin(), thin.values().end());

  const oracle::GroundTruth gt(part.mesh, nprtest::OracleCamera(*view), ep.creaseAngleDeg);
  ASSERT_GT(gt.visible().size(), 1000u);  // the parts have many visible edges
  const oracle::Score s = oracle::Compare(lines, gt, view->grid.nx, view->grid.ny);
  std::printf("%s %s: %lld line pixels, %lld visible samples of %lld, precision %.4f recall %.4f\n", c.part,
              render::ViewKindName(c.view), static_cast<long long>(s.linePixels), static_cast<long long>(s.samples),
              static_cast<long long>(gt.samplesTotal()), s.precision, s.recall);
  // Both at least 0.9 (the acceptance); within one pixel: the line is drawn on the near
  // side of the edge it marks, the edge projects between two pixel centres.
  EXPECT_GE(s.precision, 0.9);
  EXPECT_GE(s.recall, 0.9);
  if (s.precision < 0.9 || s.recall < 0.9 || std::getenv("GBCAM_NPR_ARTIFACTS")) {
    const std::string path = testing::TempDir() + "/npr_gt_" + c.part + "_" + render::ViewKindName(c.view) + ".png";
    WriteArtifact(lines, gt.Mask(), view->grid, path);
    std::printf("artifact: %s\n", path.c_str());
  }
}

INSTANTIATE_TEST_SUITE_P(
    SampleParts, GroundTruth,
    testing::Values(Case{"gearwheel", render::ViewKind::kIso}, Case{"gearwheel", render::ViewKind::kTop},
                    Case{"bracket", render::ViewKind::kIso}, Case{"bracket", render::ViewKind::kTop},
                    Case{"flange", render::ViewKind::kIso}, Case{"flange", render::ViewKind::kTop}),
    [](const testing::TestParamInfo<Case>& i) { return std::string(i.param.part) + "_" + render::ViewKindName(i.param.view); });

}  // namespace
