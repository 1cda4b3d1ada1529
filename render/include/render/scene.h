// The photoreal scene: a camera, triangle objects with materials, and point, linear and area
// lights, as plain values (meshes as gbuf::Mesh flat arrays). Units: any one length unit for
// the whole scene (gbcam's parts are in mm); radiometric quantities are relative (linear RGB).
//
// Radiometry (issue 21), for a Lambert receiver of albedo ρ:
//   area light of radiance L:             outgoing radiance ρ · L · F, F the point-to-polygon form
//                                         factor of the part of the light the point sees;
//   linear light of intensity I per unit length (isotropic: equal in every direction):
//                                         (ρ/π) · ∫ I cosθ / r² dl over the part it sees;
//   point light of intensity I:           (ρ/π) · I cosθ / r², 0 in its shadow.
// The optional specular lobe is the modified (energy-normalized) Phong lobe of Lafortune and
// Willems: f_s = k_s (n + 2)/(2π) · max(0, R·ω)^n, R the mirror direction of the view, n an integer
// exponent, so a receiver shows k_s (n + 2)/(2π) ∫ L max(0, R·ω)^n cosθ dω on top of the diffuse
// term. With ρ + k_s ≤ 1 per channel the surface reflects no more than it receives.
// Lights are not seen by the camera. A `constant` material shows its colour as it is (unlit).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <cmath>

#include "gbuf/base/status.h"
#include "gbuf/mesh.h"

namespace render {

using Vec3 = Eigen::Vector3d;
using Rgb = Eigen::Array3d;  // linear RGB

enum class CameraType { kOrtho, kPerspective };

struct Camera {
  CameraType type = CameraType::kPerspective;
  Vec3 eye{0, 0, 1}, target{0, 0, 0}, up{0, 1, 0};
  double widthUnits = 0;  // ortho: the view's width in scene units
  double fovDeg = 0;      // perspective: full angle across the image width, degrees (0, 180)
  int width = 0, height = 0;  // resolution, pixels
};

enum class MaterialKind { kLambert, kConstant };

// An image texture: linear RGB texels (row 0 at the top of the image). Texture coordinates:
// (u, v) = (0, 0) is the bottom-left corner of the image and (1, 1) its top-right one; the image
// repeats outside [0, 1]². Texel (i, j) (column i, row j from the top) is the square
// [i/W, (i+1)/W] × [1 − (j+1)/H, 1 − j/H] of (u, v), one colour all over it ("nearest texel"):
// the function the exact filter integrates.
struct Texture {
  std::string path;  // for messages
  int width = 0, height = 0;
  std::vector<float> rgb;  // 3 per texel, row-major
  Rgb Texel(int64_t i, int64_t j) const {  // wraps (repeat)
    i %= width;
    j %= height;
    if (i < 0) i += width;
    if (j < 0) j += height;
    const size_t k = 3 * (static_cast<size_t>(j) * static_cast<size_t>(width) + static_cast<size_t>(i));
    return {rgb[k], rgb[k + 1], rgb[k + 2]};
  }
  // The texel whose square holds (u, v).
  Rgb At(double u, double v) const {
    return Texel(static_cast<int64_t>(std::floor(u * width)), static_cast<int64_t>(std::floor((1 - v) * height)));
  }
  float MaxValue() const;
};

struct Material {
  MaterialKind kind = MaterialKind::kLambert;
  Rgb diffuse{0.8, 0.8, 0.8};  // Lambert albedo ρ, each in [0, 1]
  Rgb specular{0, 0, 0};       // k_s of the modified Phong lobe, each in [0, 1]
  int exponent = 0;            // Phong exponent n, an integer in [0, kMaxPhongExponent]
  Rgb constant{0, 0, 0};       // kConstant: the colour shown, as it is
  // Optional: multiplies `diffuse` (Lambert) or `constant` texel by texel, over the object's
  // per-vertex (u, v). The cross scan renderer integrates it exactly over each visible piece;
  // the supersampled one reads the texel at each sub-sample.
  std::shared_ptr<const Texture> texture;
  bool HasSpecular() const { return kind == MaterialKind::kLambert && (specular > 0).any(); }
};

// The closed forms cost O(n) per edge: exponents beyond this are refused, not slowly evaluated.
constexpr int kMaxPhongExponent = 10000;

struct Object {
  std::string name;        // for messages: the file or "object N"
  gbuf::Mesh mesh;         // world coordinates (the transform already applied)
  std::vector<Eigen::Vector2d> uv;  // texture coordinates per mesh vertex (empty: none)
  Material material;
  bool cameraVisible = true;  // false: hidden from the camera, still casts shadows
};

enum class LightType { kPoint, kLinear, kArea };

struct Light {
  LightType type = LightType::kArea;
  Vec3 position{0, 0, 0};       // point
  Vec3 a{0, 0, 0}, b{0, 0, 0};  // linear: the segment
  std::vector<Vec3> vertices;   // area: a planar simple polygon (convex or concave); it emits on
                                // the side its vertex order's right-hand normal points to
  Rgb intensity{0, 0, 0};       // point: I; linear: I per unit length
  Rgb radiance{0, 0, 0};        // area: L
};

enum class ShadeMode {
  kExact,       // light clipping: the visible part of each light, closed-form integrals
  kMonteCarlo,  // N stratified light samples per shaded point, same candidate occluders
};

// Primary visibility and the pixel filter.
enum class AntiAlias {
  kExact,        // the cross scan buffer: each visible piece's exact area, shaded once per
                 // triangle and pixel; point lights' shadows by two passes (render/exact_render.h)
  kSupersample,  // aa × aa sub-samples per pixel, each shaded (shadow rays for point lights)
};
enum class PixelFilter {
  kBox,   // the pixel's square
  kTent,  // (1 − |dx|)(1 − |dy|) over the 2 × 2 pixels about the centre (exact mode only)
};

struct RenderSettings {
  ShadeMode mode = ShadeMode::kExact;
  int samples = 64;          // kMonteCarlo: light samples per shaded point and light
  AntiAlias antiAlias = AntiAlias::kExact;
  int aa = 2;                // kSupersample: aa × aa sub-samples per pixel (box filter)
  PixelFilter filter = PixelFilter::kBox;
  int shadowResolution = 0;  // exact: pixels per side of each cube face of a point light's view
                             // (0: from the image size); any value gives the same shadows
  double exposureStops = 0;  // PNG only: the linear value is multiplied by 2^exposure
  Rgb background{0, 0, 0};   // radiance where no object is seen
  bool useBuffer = true;     // false: every polygon is a candidate (the baseline of the buffer)
};

struct Scene {
  Camera camera;
  std::vector<Object> objects;
  std::vector<Light> lights;
  RenderSettings settings;
};

// Checks every value a render relies on (finite numbers, a camera that can see, materials in
// range, planar simple light polygons, lights of non-zero size) and names the offending item.
gbuf::Status ValidateScene(const Scene& scene);

}  // namespace render
