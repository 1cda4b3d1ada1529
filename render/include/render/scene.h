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
#include <string>
#include <vector>

#include <Eigen/Core>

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

struct Material {
  MaterialKind kind = MaterialKind::kLambert;
  Rgb diffuse{0.8, 0.8, 0.8};  // Lambert albedo ρ, each in [0, 1]
  Rgb specular{0, 0, 0};       // k_s of the modified Phong lobe, each in [0, 1]
  int exponent = 0;            // Phong exponent n, an integer in [0, kMaxPhongExponent]
  Rgb constant{0, 0, 0};       // kConstant: the colour shown, as it is
  bool HasSpecular() const { return kind == MaterialKind::kLambert && (specular > 0).any(); }
};

// The closed forms cost O(n) per edge: exponents beyond this are refused, not slowly evaluated.
constexpr int kMaxPhongExponent = 10000;

struct Object {
  std::string name;        // for messages: the file or "object N"
  gbuf::Mesh mesh;         // world coordinates (the transform already applied)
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

struct RenderSettings {
  ShadeMode mode = ShadeMode::kExact;
  int samples = 64;          // kMonteCarlo: light samples per shaded point and light
  int aa = 2;                // primary visibility: aa × aa sub-samples per pixel (box filter)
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
