// Ready-made scenes for `gbcam preview --style photo`: a part (or a machined stock height field)
// on a floor under a default light, seen from a three-quarter view, so a user gets a photoreal
// picture without writing a scene file.
#pragma once

#include "gbuf/raster.h"
#include "render/scene.h"

namespace render {

enum class PreviewLight {
  kPanel,  // a rectangular panel above and to the side (soft shadows, broad highlights)
  kTube,   // a linear tube light at the same place (shadows soft along its length only)
  kPoint,  // a point light there (hard shadows)
};

struct PreviewOptions {
  PreviewLight light = PreviewLight::kPanel;
  int width = 800, height = 600;
  double azimuthDeg = -60;   // camera direction about +Z, from +X (−60: from the front right)
  double elevationDeg = 35;  // above the horizon
  double lightAzimuthDeg = 50;    // light direction relative to the camera's
  double lightElevationDeg = 55;
  double fill = 0.2;         // a dim point light at the eye (its shadows are hidden), relative strength
  bool floor = true;         // a floor under the part (catches its shadow)
  Material part;             // default: light steel, Lambert 0.52–0.58 plus a Phong lobe 0.25 / 60
};

PreviewOptions DefaultPreviewOptions();

// The scene: camera fitted to the part's bounding sphere, light sized and placed from the part's
// bounding box, its strength set so a surface at the part's centre turned to the light shows its
// albedo, and the fill so one turned to the eye shows `fill` times it (exposure 0 clips nothing
// lit head-on). Fails for an empty mesh or bad options.
gbuf::Expected<Scene> PreviewScene(const gbuf::Mesh& part, const PreviewOptions& options);

// The closed solid under a height field (a stock): the top surface through the samples at pixel
// centres (two triangles per cell), walls down to floorZ around the grid's border and a bottom.
// Cells equal to `empty` (or not finite) are taken at floorZ. Needs at least 2 × 2 samples and
// floorZ below every sample.
gbuf::Expected<gbuf::Mesh> HeightfieldSolid(const gbuf::Raster<double>& z, double floorZ, double empty);

}  // namespace render
