// The scene file: TOML (toml++, private to this unit). Every key is listed in
// samples/render/README.md; an unknown key, a missing one or a bad value is an error naming the
// file, line and column. Mesh files are read by libgbuf (STL, OBJ, OFF, PLY in double precision;
// a CSG part — OpenSCAD's .csg export or gbcam's .toml tree — is meshed by CGAL at `fn`
// fragments per circle, default 64), relative to the scene file's folder. Volume parts are not
// read (mesh their iso-surface first).
//
//   [render]   mode = "exact" | "mc:N", aa = "exact" | "ss:N" | K (K × K), filter = "box" | "tent",
//              shadow_resolution = 0, exposure = 0, background = [r, g, b], buffer = true
//   [camera]   type = "perspective" | "ortho", eye, target, up = [0, 0, 1],
//              fov_deg (perspective: across the width) | width (ortho: scene units),
//              resolution = [w, h]
//   [[object]] mesh = "FILE" (fn = 64 for CSG parts) | vertices = [[x, y, z], ...] +
//              triangles = [[i, j, k], ...] (0-based),
//              transform = { up = "z" | "y", scale = s | [sx, sy, sz], rotate_deg = [ax, ay, az],
//                            translate = [x, y, z] } (applied in that order) or a 3×4 / 4×4
//              row-major matrix, diffuse = [r, g, b] (or one number), specular, exponent
//              (an integer), or constant = [r, g, b]; texture = "FILE" (multiplies diffuse or
//              constant) with uv = [[u, v], ...] (one per vertex of an inline mesh);
//              camera_visible = true; name
//   [[light]]  type = "point" (position, intensity) | "linear" (a, b, intensity per unit length)
//              | "area" (vertices, radiance); colours are one number or [r, g, b]
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "render/scene.h"

namespace render {

// One scene-file key: its table ("scene" for the top level, "render", "camera", "object",
// "transform" for an object's transform table, "light point", "light linear", "light area"),
// name, unit, default, range and meaning. The reader accepts exactly these keys (an unknown
// one is an error listing them) and `gbcam keys` writes docs/keys.md from the same table.
struct SceneKey {
  std::string table, key, unit, def, range, what;
};
const std::vector<SceneKey>& SceneKeys();

gbuf::Expected<Scene> ReadScene(const std::string& path);

// `name` is used in messages; relative mesh paths are resolved against `baseDir`.
gbuf::Expected<Scene> ParseScene(std::string_view text, const std::string& name, const std::string& baseDir);

// "exact" or "mc:N" (N ≥ 1 light samples per shaded point and light) into settings.
gbuf::Status ParseShadeMode(const std::string& text, RenderSettings& settings);

// Anti-aliasing: "exact" (the cross scan buffer), "ss:N" (N = K² sub-samples per pixel, K in
// 1..16) or "K" (K × K sub-samples, the older form) into settings.
gbuf::Status ParseAntiAlias(const std::string& text, RenderSettings& settings);

// Pixel filter: "box" or "tent" into settings.
gbuf::Status ParseFilter(const std::string& text, RenderSettings& settings);

}  // namespace render
