// The photoreal renderer: primary visibility by a z-buffer of the camera-visible triangles
// (libgbuf's exact rasterizer on aa × aa sub-samples per pixel, at the sub-pixel centres), every
// sub-sample shaded at the exact point where its camera ray meets the triangle it sees, and each
// pixel the mean of its sub-samples: the box filter over the pixel's square by the midpoint rule
// with aa² points (the later cross scan buffer issue makes the coverage exact; the shading call
// below already takes any point). Exact mode: no light sampling anywhere (light clipping and
// closed forms per sub-sample). Monte Carlo mode: stratified light samples on the same candidate
// occluders, for speed-against-error comparisons.
//
// Threads: oneTBB over image rows; every value depends only on the scene and the sub-sample
// (Monte Carlo seeds are hashed from the sub-sample and light index), never on the schedule.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "render/geometry.h"
#include "render/light_clip.h"
#include "render/ray_buffer.h"
#include "render/scene.h"

namespace render {

// Linear RGB, row 0 at the top of the picture.
struct Image {
  int width = 0, height = 0;
  std::vector<float> rgb;  // 3 per pixel, row-major
  Rgb at(int x, int y) const {
    const size_t k = 3 * (static_cast<size_t>(y) * width + x);
    return {rgb[k], rgb[k + 1], rgb[k + 2]};
  }
};

// Work counts over all shaded points and lights (for the buffer's figures of merit).
struct ShadeStats {
  int64_t points = 0;     // shading calls × lights that reached the occluder search
  int64_t listed = 0;     // entries in the buffer cells the points visited
  ClipStats clip;         // candidates (after the buffer's bound test), occluders, edges, pieces
  int64_t shadowRays = 0; // Monte Carlo and point lights
  void Add(const ShadeStats& o) {
    points += o.points;
    listed += o.listed;
    clip.candidates += o.clip.candidates;
    clip.occluders += o.clip.occluders;
    clip.edges += o.clip.edges;
    clip.pieces += o.clip.pieces;
    shadowRays += o.shadowRays;
  }
};

// Per-thread scratch for Shader::Shade.
struct ShadeScratch {
  explicit ShadeScratch(int32_t triangles) : clip(triangles) {}
  ClipScratch clip;
  std::vector<int32_t> candidates;
  std::vector<EdgeRay> visible, spec;
  std::vector<std::array<double, 2>> intervals;
  std::vector<double> work;
};

// A scene prepared for shading: its occluder geometry, each light's frame and ray-oriented
// buffer (or the every-polygon baseline). Immutable after Create; Shade is thread-safe.
class Shader {
 public:
  // Fails with the light's number and reason for a light that cannot be used.
  static gbuf::Expected<std::unique_ptr<Shader>> Create(const Scene& scene, bool useBuffer);

  // Radiance leaving q.p toward the viewer (toViewer: unit, from the point to the eye) for
  // material m under every light. q.n must be unit and on the viewer's side. Constant materials
  // return their colour. `seed` drives the Monte Carlo samples (ignored in exact mode).
  // Self-occlusion: a point computed on a triangle lies within rounding of the planes of the
  // triangles around it, and one that is an ulp behind a neighbour it touches (a shared edge
  // through a pixel centre) would see that neighbour cover half its sky. So the point is lifted
  // along q.n by liftDistance() (1e-9 of the scene's size, plus 4e-13 of its largest coordinate)
  // before lights are clipped or sampled: 6 orders above the rounding, 9 below the geometry.
  // Equals Σ over lights of m.diffuse ⊙ terms.diffuse + m.specular ⊙ terms.specular (ShadeLight).
  Rgb Shade(const ShadePoint& q, const Vec3& toViewer, const Material& m, ShadeMode mode,
            int samples, uint64_t seed, ShadeScratch& scratch, ShadeStats* stats = nullptr) const;

  // One light's contribution at q as factors of the material's colours: the radiance is
  // albedo ⊙ diffuse + k_s ⊙ specular, so a texture can vary the albedo over a piece. Only
  // m.exponent and whether m has a specular lobe are read. occlusion = false: a point light
  // is taken unshadowed (the two-pass shadows of the cross scan buffer decide where it is hidden).
  struct LightTerms {
    Rgb diffuse{0, 0, 0}, specular{0, 0, 0};
  };
  LightTerms ShadeLight(size_t light, const ShadePoint& q, const Vec3& toViewer, const Material& m, ShadeMode mode,
                        int samples, uint64_t seed, ShadeScratch& scratch, ShadeStats* stats = nullptr,
                        bool occlusion = true) const;
  size_t lightCount() const { return lights_.size(); }
  LightType lightType(size_t i) const { return lights_[i].type; }
  const Vec3& lightPosition(size_t i) const { return lights_[i].position; }

  const SceneGeometry& geometry() const { return geom_; }
  const RayBuffer& buffer(size_t light) const { return *buffers_[light]; }
  double buildSeconds() const { return buildSeconds_; }
  double liftDistance() const { return lift_; }

 private:
  struct LightData {
    LightType type;
    AreaLightFrame area;
    LinearLightFrame linear;
    Vec3 position;
    Rgb intensity;
  };
  SceneGeometry geom_;
  std::vector<LightData> lights_;
  std::vector<std::unique_ptr<RayBuffer>> buffers_;
  double buildSeconds_ = 0;
  double lift_ = 0;
};

struct ExactStats;

struct RenderStats {
  int64_t pixels = 0, subSamples = 0, hitSamples = 0;  // exact: fragments, fragments shaded
  int64_t triangles = 0, cameraTriangles = 0;
  std::vector<int64_t> stored, entries;  // per light: polygons after reduction, buffer entries
  ShadeStats shade;
  double prepareSeconds = 0, visibilitySeconds = 0, shadeSeconds = 0;
  std::shared_ptr<const ExactStats> exactStats;  // exact anti-aliasing: its own figures
};

// fraction in [0, 1], called on the calling thread between bands of rows.
using Progress = std::function<void(double fraction)>;

// Renders the scene with its settings. Fails on an invalid scene (ValidateScene) or light.
gbuf::Expected<Image> Render(const Scene& scene, const Progress& progress = {}, RenderStats* stats = nullptr);

}  // namespace render
