// gbcam preview PART: a picture of a part (or a job's part, or a machined stock) without a scene
// file. --style npr (default): a line drawing from any view (preview_npr.cpp); --style photo:
// photoreal under a default light (preview_cmd.cpp).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "render_cmd.h"

namespace app {

struct PreviewArgs {
  PartArgs part;                 // a mesh, a CSG tree, a JOB.toml (npr), or a saved stock (.exr, photo)
  std::string style = "npr";     // npr | photo
  std::string size;              // WxH pixels (photo default 800x600; npr default --width/--height)
  // photo
  std::string light = "panel";   // panel | tube | point
  double azimuthDeg = -60, elevationDeg = 35;
  double fillLight = 0.2;
  bool noFloor = false;
  RenderArgs render;             // outs, mode, aa, exposure
  // npr
  std::string view = "iso";      // top, front, side, iso, camera:EX,EY,EZ,TX,TY,TZ[,FOV]
  double fovDeg = 0;             // named views: 0 orthographic, else perspective
  std::string lines = "profile,crease,boundary";
  std::string fill = "toon";     // toon, white, tone
  int widthPx = 1200, heightPx = 0;
  double creaseDeg = 30;
  double contourMm = 0;          // 0: automatic
  double hatchPx = 3.5;
  std::string program;           // G-code drawn over the part
  std::vector<std::string> lineStyles;  // KIND=WIDTH[:RRGGBB[:OPACITY]]
};
int RunPreview(const PreviewArgs& a);
int RunPreviewNpr(const PreviewArgs& a);  // preview_npr.cpp

}  // namespace app
