// gbcam render: a photoreal scene file to images (render::Render), and the render-and-write
// step `gbcam preview --style photo` shares. Parsing lives in main.cpp; the work in render/.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace render {
struct Scene;
}

namespace app {

struct RenderArgs {
  std::string scene;
  std::vector<std::string> outs;   // .exr / .pfm (linear float) or .png (tone-mapped)
  std::string mode;                // "" = the scene's; "exact" or "mc:N"
  std::string aa;                  // "" = the scene's; "exact", "ss:N" or K (K x K)
  std::string filter;              // "" = the scene's; "box" or "tent"
  std::optional<double> zoom;      // re-render from the buffer at this scale (exact only)
  std::string crop;                // "X,Y,W,H" in the camera's pixels: the window re-rendered
  std::optional<double> exposure;  // stops, PNG only
  bool noBuffer = false;           // every polygon a candidate (the buffer's baseline)
};
int RunRender(const RenderArgs& a);

// "" or the message for an --out, --mode, --aa, --filter, --zoom, --crop or --exposure a render
// cannot take.
std::string CheckRenderArgs(const RenderArgs& a);

// Applies the overrides, renders (progress on a terminal), writes every output and prints one
// summary line. Returns the exit status.
int RenderAndWrite(render::Scene& scene, const RenderArgs& overrides, const std::string& what);

}  // namespace app
