#include "render/preview.h"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

#include "render/light_clip.h"
#include "render/light_integrals.h"

namespace render {

namespace {

using gbuf::ErrorCode;
using gbuf::Status;

Vec3 Dir(double azDeg, double elDeg) {
  const double az = azDeg * std::numbers::pi / 180, el = elDeg * std::numbers::pi / 180;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

// A w × h rectangle centred at c facing `toward` (its emitting side), long side horizontal.
Light Panel(const Vec3& c, const Vec3& toward, double w, double h) {
  const Vec3 n = (toward - c).normalized();
  Vec3 side = n.cross(Vec3::UnitZ());
  if (side.norm() < 1e-9) side = Vec3::UnitX();
  side.normalize();
  const Vec3 up = side.cross(n);  // n = side × up, so the order below emits along n
  Light l;
  l.type = LightType::kArea;
  const Vec3 a = 0.5 * w * side, b = 0.5 * h * up;
  l.vertices = {c - a - b, c + a - b, c + a + b, c - a + b};
  if ((l.vertices[1] - l.vertices[0]).cross(l.vertices[2] - l.vertices[0]).dot(n) < 0)
    std::reverse(l.vertices.begin(), l.vertices.end());
  return l;
}

double FormFactorAt(const Light& l, const Vec3& p, const Vec3& n) {
  std::vector<EdgeRay> edges;
  const size_t k = l.vertices.size();
  for (size_t i = 0; i < k; ++i) edges.push_back({l.vertices[i] - p, l.vertices[(i + 1) % k] - p});
  // Counter-clockwise about the emitting normal is counter-clockwise as seen from p in front.
  return CosineIntegral(edges, n) / std::numbers::pi;
}

}  // namespace

PreviewOptions DefaultPreviewOptions() {
  PreviewOptions o;
  o.part.diffuse = Rgb(0.52, 0.54, 0.58);  // light steel: a bluish grey with a broad sheen
  o.part.specular = Rgb(0.25, 0.25, 0.25);
  o.part.exponent = 60;
  return o;
}

gbuf::Expected<Scene> PreviewScene(const gbuf::Mesh& part, const PreviewOptions& o) {
  if (part.triangles.empty()) return Status{ErrorCode::kNoTriangles, "the part has no triangle"};
  if (o.width < 1 || o.height < 1 || o.width > 16384 || o.height > 16384)
    return Status{ErrorCode::kInvalidArgument, "preview size must be 1..16384 pixels each way"};
  if (!(o.fill >= 0 && o.fill <= 10)) return Status{ErrorCode::kInvalidArgument, "fill must be in [0, 10]"};
  const gbuf::Bbox3 bb = part.Bounds();
  const double d = std::max(bb.diagonal(), 1e-9);
  const Vec3 c = 0.5 * (bb.min + bb.max);
  Scene s;
  Object obj;
  obj.name = "part";
  obj.mesh = part;
  obj.material = o.part;
  s.objects.push_back(std::move(obj));
  if (o.floor) {
    Object fl;
    fl.name = "floor";
    const double z = bb.min.z(), r = 2.0 * d;
    fl.mesh.vertices = {{c.x() - r, c.y() - r, z}, {c.x() + r, c.y() - r, z}, {c.x() + r, c.y() + r, z}, {c.x() - r, c.y() + r, z}};
    fl.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    fl.material.diffuse = Rgb(0.5, 0.48, 0.45);
    s.objects.push_back(std::move(fl));
  }
  // Camera: the bounding sphere fills 90% of the smaller field of view.
  Camera& cam = s.camera;
  cam.type = CameraType::kPerspective;
  cam.width = o.width;
  cam.height = o.height;
  cam.fovDeg = 30;
  const double halfH = std::atan(std::tan(0.5 * cam.fovDeg * std::numbers::pi / 180) * o.height / o.width);
  const double halfMin = std::min(0.5 * cam.fovDeg * std::numbers::pi / 180, halfH);
  const double dist = 0.5 * d / std::sin(halfMin) / 0.9;
  cam.target = c;
  cam.eye = c + dist * Dir(o.azimuthDeg, o.elevationDeg);
  cam.up = Vec3::UnitZ();
  if (std::fabs(Dir(o.azimuthDeg, o.elevationDeg).z()) > 0.999) cam.up = Vec3::UnitY();
  // Key light: at 1.6 diagonals from the centre, above and to the side of the camera; a panel
  // of 0.45 × 0.3 diagonals (its penumbrae about a fifth of the shadow's length: soft, and the
  // pyramid from a point to it stays narrow enough that the clipping per point stays cheap).
  const Vec3 ldir = Dir(o.azimuthDeg + o.lightAzimuthDeg, o.lightElevationDeg);
  const Vec3 lc = c + 1.6 * d * ldir;
  // Strength: a surface at the part's centre turned to the light shows its albedo (so faces lit
  // head-on are not clipped at exposure 0), i.e. it receives irradiance π.
  if (o.light == PreviewLight::kPanel) {
    Light l = Panel(lc, c, 0.45 * d, 0.3 * d);
    l.radiance = Rgb::Constant(1.0 / FormFactorAt(l, c, ldir));
    s.lights.push_back(l);
  } else if (o.light == PreviewLight::kTube) {
    Vec3 side = ldir.cross(Vec3::UnitZ());
    if (side.norm() < 1e-9) side = Vec3::UnitX();
    side.normalize();
    Light l;
    l.type = LightType::kLinear;
    l.a = lc - 0.4 * d * side;
    l.b = lc + 0.4 * d * side;
    const double e = SegmentCosine(c, l.a, side, 0, 0.8 * d, ldir);
    l.intensity = Rgb::Constant(std::numbers::pi / e);
    s.lights.push_back(l);
  } else {
    Light l;
    l.type = LightType::kPoint;
    l.position = lc;
    l.intensity = Rgb::Constant(std::numbers::pi * (lc - c).squaredNorm());
    s.lights.push_back(l);
  }
  if (o.fill > 0) {
    // Fill: a point light at the eye, `fill` times as strong for a surface facing it. Its shadows
    // fall exactly behind what the camera sees, so they never show, and it costs one shadow ray
    // per point (a fill panel would double the clipping work for light the eye reads only as
    // "not black").
    Light f;
    f.type = LightType::kPoint;
    f.position = cam.eye;
    f.intensity = Rgb::Constant(o.fill * std::numbers::pi * (cam.eye - c).squaredNorm());
    s.lights.push_back(f);
  }
  s.settings.aa = 2;
  if (Status v = ValidateScene(s); !v.ok()) return v;
  return s;
}

gbuf::Expected<gbuf::Mesh> HeightfieldSolid(const gbuf::Raster<double>& z, double floorZ, double empty) {
  const int nx = z.nx(), ny = z.ny();
  if (nx < 2 || ny < 2) return Status{ErrorCode::kEmptyRegion, "a height field needs at least 2 x 2 samples"};
  if (!std::isfinite(floorZ)) return Status{ErrorCode::kNonFinite, "the height field's floor is not finite"};
  const gbuf::Grid& g = z.grid();
  gbuf::Mesh m;
  auto zat = [&](int i, int j) {
    const double v = z.at(i, j);
    return (v == empty || !std::isfinite(v)) ? floorZ : v;
  };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      if (zat(i, j) < floorZ)
        return Status{ErrorCode::kInvalidArgument, "the height field's floor is above sample (" +
                                                       std::to_string(i) + ", " + std::to_string(j) + ")"};
      m.vertices.emplace_back(g.cx(i), g.cy(j), zat(i, j));
    }
  auto top = [&](int i, int j) { return static_cast<int32_t>(j * nx + i); };
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      // Split each cell along the diagonal whose ends differ least in z (the flatter fold).
      const int32_t a = top(i, j), b = top(i + 1, j), c = top(i + 1, j + 1), d = top(i, j + 1);
      if (std::fabs(m.vertices[a].z() - m.vertices[c].z()) <= std::fabs(m.vertices[b].z() - m.vertices[d].z())) {
        m.triangles.push_back({a, b, c});
        m.triangles.push_back({a, c, d});
      } else {
        m.triangles.push_back({a, b, d});
        m.triangles.push_back({b, c, d});
      }
    }
  // Border loop counter-clockwise seen from above, its floor copy, walls and a bottom fan.
  std::vector<int32_t> ring;
  for (int i = 0; i < nx - 1; ++i) ring.push_back(top(i, 0));
  for (int j = 0; j < ny - 1; ++j) ring.push_back(top(nx - 1, j));
  for (int i = nx - 1; i > 0; --i) ring.push_back(top(i, ny - 1));
  for (int j = ny - 1; j > 0; --j) ring.push_back(top(0, j));
  const int32_t base = static_cast<int32_t>(m.vertices.size());
  for (const int32_t v : ring) m.vertices.emplace_back(m.vertices[v].x(), m.vertices[v].y(), floorZ);
  const int32_t n = static_cast<int32_t>(ring.size());
  for (int32_t k = 0; k < n; ++k) {
    const int32_t t0 = ring[k], t1 = ring[(k + 1) % n], b0 = base + k, b1 = base + (k + 1) % n;
    m.triangles.push_back({t0, b0, b1});
    m.triangles.push_back({t0, b1, t1});
  }
  const int32_t centre = static_cast<int32_t>(m.vertices.size());
  m.vertices.emplace_back(0.5 * (g.cx(0) + g.cx(nx - 1)), 0.5 * (g.cy(0) + g.cy(ny - 1)), floorZ);
  for (int32_t k = 0; k < n; ++k) m.triangles.push_back({centre, base + (k + 1) % n, base + k});
  return m;
}

}  // namespace render
