// gbcam preview PART --style photo: a picture of a part (or a machined stock) without a scene
// file. The style switch is here so other styles (npr) add a branch, not a command.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "render_cmd.h"

namespace app {

struct PreviewArgs {
  PartArgs part;                 // a mesh, a CSG tree, or a saved stock height field (.exr)
  std::string style = "photo";
  std::string light = "panel";   // panel | tube | point
  std::string size = "800x600";  // WxH pixels
  double azimuthDeg = -60, elevationDeg = 35;
  double fill = 0.2;
  bool noFloor = false;
  RenderArgs render;             // outs, mode, aa, exposure
};
int RunPreview(const PreviewArgs& a);

}  // namespace app
