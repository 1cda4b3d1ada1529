#include "render/scene.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <string>

#include "render/light_clip.h"

namespace render {

namespace {

using gbuf::ErrorCode;
using gbuf::Status;

bool Finite(const Rgb& c) { return c.allFinite(); }
bool InUnit(const Rgb& c) { return (c >= 0).all() && (c <= 1).all(); }

}  // namespace

float Texture::MaxValue() const {
  float m = 0;
  for (const float v : rgb) m = std::max(m, v);
  return m;
}

Status ValidateScene(const Scene& s) {
  const Camera& c = s.camera;
  if (!c.eye.allFinite() || !c.target.allFinite() || !c.up.allFinite())
    return {ErrorCode::kNonFinite, "camera: eye, target and up must be finite"};
  const Vec3 fwd = c.target - c.eye;
  if (!(fwd.norm() > 0)) return {ErrorCode::kInvalidArgument, "camera: target equals eye"};
  if (!(fwd.normalized().cross(c.up).norm() > 1e-9))
    return {ErrorCode::kInvalidArgument, "camera: up is parallel to the view direction (or zero)"};
  if (c.width < 1 || c.height < 1 || c.width > 16384 || c.height > 16384)
    return {ErrorCode::kInvalidArgument, "camera: resolution must be 1..16384 pixels each way, got " +
                                             std::to_string(c.width) + " x " + std::to_string(c.height)};
  if (c.type == CameraType::kOrtho && !(c.widthUnits > 0 && std::isfinite(c.widthUnits)))
    return {ErrorCode::kInvalidArgument, "camera: an ortho camera needs width > 0"};
  if (c.type == CameraType::kPerspective && !(c.fovDeg > 0 && c.fovDeg < 180))
    return {ErrorCode::kInvalidArgument, "camera: fov_deg must be in (0, 180)"};
  const RenderSettings& r = s.settings;
  if (r.aa < 1 || r.aa > 16) return {ErrorCode::kInvalidArgument, "render: aa must be 1..16 (sub-samples per pixel side)"};
  if (r.filter == PixelFilter::kTent && r.antiAlias != AntiAlias::kExact)
    return {ErrorCode::kInvalidArgument, "render: the tent filter needs exact anti-aliasing (aa = \"exact\")"};
  if (r.shadowResolution < 0 || r.shadowResolution > 8192)
    return {ErrorCode::kInvalidArgument, "render: shadow_resolution must be 0 (automatic) or 1..8192"};
  if (r.samples < 1 || r.samples > (1 << 20))
    return {ErrorCode::kInvalidArgument, "render: Monte Carlo samples must be 1..1048576"};
  if (!std::isfinite(r.exposureStops)) return {ErrorCode::kNonFinite, "render: exposure must be finite"};
  if (!Finite(r.background) || (r.background < 0).any())
    return {ErrorCode::kInvalidArgument, "render: background must be finite and >= 0"};
  for (size_t i = 0; i < s.objects.size(); ++i) {
    const Object& o = s.objects[i];
    const std::string who = "object " + std::to_string(i + 1) + " (" + o.name + "): ";
    if (o.mesh.triangles.empty()) return {ErrorCode::kNoTriangles, who + "has no triangle"};
    for (const auto& v : o.mesh.vertices)
      if (!v.allFinite()) return {ErrorCode::kNonFinite, who + "a vertex is not finite"};
    const int32_t nv = static_cast<int32_t>(o.mesh.vertices.size());
    for (size_t t = 0; t < o.mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k)
        if (o.mesh.triangles[t][k] < 0 || o.mesh.triangles[t][k] >= nv)
          return {ErrorCode::kBadIndex, who + "triangle " + std::to_string(t + 1) + " refers to vertex " +
                                            std::to_string(o.mesh.triangles[t][k]) + " of " + std::to_string(nv)};
    const Material& m = o.material;
    if (!o.uv.empty() && o.uv.size() != o.mesh.vertices.size())
      return {ErrorCode::kInvalidArgument, who + "uv has " + std::to_string(o.uv.size()) + " entries for " +
                                               std::to_string(o.mesh.vertices.size()) + " vertices"};
    for (const auto& uv : o.uv)
      if (!uv.allFinite()) return {ErrorCode::kNonFinite, who + "a texture coordinate is not finite"};
    if (m.texture) {
      if (o.uv.empty()) return {ErrorCode::kInvalidArgument, who + "a texture needs uv (one [u, v] per vertex)"};
      if (m.texture->width < 1 || m.texture->height < 1 ||
          m.texture->rgb.size() != static_cast<size_t>(m.texture->width) * m.texture->height * 3)
        return {ErrorCode::kInvalidArgument, who + "texture " + m.texture->path + " has no texels"};
      for (const float v : m.texture->rgb)
        if (!std::isfinite(v) || v < 0)
          return {ErrorCode::kInvalidArgument, who + "texture " + m.texture->path + " has a negative or non-finite texel"};
      if (m.kind == MaterialKind::kLambert && ((m.diffuse * m.texture->MaxValue()) > 1).any())
        return {ErrorCode::kInvalidArgument, who + "diffuse times the texture's largest texel must be <= 1 (an albedo)"};
    }
    if (m.kind == MaterialKind::kConstant) {
      if (!Finite(m.constant) || (m.constant < 0).any())
        return {ErrorCode::kInvalidArgument, who + "constant colour must be finite and >= 0"};
      continue;
    }
    if (!InUnit(m.diffuse)) return {ErrorCode::kInvalidArgument, who + "diffuse albedo must be in [0, 1]"};
    if (!InUnit(m.specular)) return {ErrorCode::kInvalidArgument, who + "specular must be in [0, 1]"};
    if (m.exponent < 0 || m.exponent > kMaxPhongExponent)
      return {ErrorCode::kInvalidArgument, who + "exponent must be an integer in [0, " + std::to_string(kMaxPhongExponent) + "]"};
  }
  for (size_t i = 0; i < s.lights.size(); ++i) {
    const Light& l = s.lights[i];
    const std::string who = "light " + std::to_string(i + 1) + ": ";
    if (l.type == LightType::kArea) {
      if (!Finite(l.radiance) || (l.radiance < 0).any())
        return {ErrorCode::kInvalidArgument, who + "radiance must be finite and >= 0"};
      auto f = MakeAreaLightFrame(l);
      if (!f) return {f.status().code(), who + f.status().message()};
    } else {
      if (!Finite(l.intensity) || (l.intensity < 0).any())
        return {ErrorCode::kInvalidArgument, who + "intensity must be finite and >= 0"};
      if (l.type == LightType::kPoint && !l.position.allFinite())
        return {ErrorCode::kNonFinite, who + "position is not finite"};
      if (l.type == LightType::kLinear) {
        auto f = MakeLinearLightFrame(l);
        if (!f) return {f.status().code(), who + f.status().message()};
      }
    }
  }
  return {};
}

}  // namespace render
