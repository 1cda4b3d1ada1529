// The renderer end to end, the Monte Carlo mode, the scene file, image output, height-field
// solids and the preview scene (issue 21).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <numbers>

#include "reference.h"
#include "render/image_io.h"
#include "render/preview.h"
#include "render/renderer.h"
#include "render/scene_io.h"

namespace {

using render::Rgb;
using render::Vec3;
constexpr double kPi = std::numbers::pi;

std::string TempDir() {
  auto d = std::filesystem::temp_directory_path() / ("gbcam-render-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d.string();
}

render::Object Floor(double half, double z, Rgb albedo) {
  render::Object f;
  f.name = "floor";
  f.mesh.vertices = {{-half, -half, z}, {half, -half, z}, {half, half, z}, {-half, half, z}};
  f.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  f.material.diffuse = albedo;
  return f;
}

// Ortho camera straight down at the floor: pixel (x, y) sees the square of side w/res at the
// image position; sub-samples at the aa × aa grid centres.
render::Scene TopDown(int res, double width, int aa) {
  render::Scene s;
  s.camera.type = render::CameraType::kOrtho;
  s.camera.eye = Vec3(0, 0, 10);
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 1, 0);
  s.camera.widthUnits = width;
  s.camera.width = s.camera.height = res;
  s.settings.aa = aa;
  s.settings.antiAlias = render::AntiAlias::kSupersample;  // these tests know the sub-sample points
  return s;
}

// The world point of sub-sample (sx, sy) of pixel (x, y) (row y from the top) of TopDown.
Vec3 SubSample(int x, int y, int sx, int sy, int res, double width, int aa) {
  const double pitch = width / (res * aa);
  return {-0.5 * width + (x * aa + sx + 0.5) * pitch, 0.5 * width - (y * aa + (aa - 1 - sy) + 0.5) * pitch, 0};
}

TEST(Renderer, LitFloorIsAlbedoTimesRadianceTimesFormFactor) {
  // No occluder: every pixel = ρ · L · (mean of the closed-form parallel-rectangle form factor
  // over its sub-samples). Tolerance 2e-7 relative (the image is float).
  const int res = 16, aa = 2;
  const double width = 4;
  render::Scene s = TopDown(res, width, aa);
  s.objects.push_back(Floor(10, 0, Rgb(0.6, 0.5, 0.4)));
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = {{-1, -0.5, 3}, {-1, 1.5, 3}, {1.5, 1.5, 3}, {1.5, -0.5, 3}};
  l.radiance = Rgb(2, 2, 2);
  s.lights.push_back(l);
  render::RenderStats st;
  auto img = render::Render(s, {}, &st);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  EXPECT_EQ(st.hitSamples, res * res * aa * aa);
  for (int y = 0; y < res; y += 3)
    for (int x = 0; x < res; x += 3) {
      double f = 0;
      for (int sy = 0; sy < aa; ++sy)
        for (int sx = 0; sx < aa; ++sx) {
          const Vec3 p = SubSample(x, y, sx, sy, res, width, aa);
          f += refq::ParallelRectangle(-1 - p.x(), 1.5 - p.x(), -0.5 - p.y(), 1.5 - p.y(), 3);
        }
      f /= aa * aa;
      EXPECT_NEAR(img->at(x, y)[0], 0.6 * 2 * f, 2e-7 * 0.6 * 2 * f) << x << "," << y;
      EXPECT_NEAR(img->at(x, y)[2], 0.4 * 2 * f, 2e-7 * 0.4 * 2 * f) << x << "," << y;
    }
}

TEST(Renderer, LinearAndPointLightsOnTheFloor) {
  // (ρ/π) ∫ I cosθ / r² dl by the τ antiderivative, and (ρ/π) I cosθ / r², at the sub-samples.
  const int res = 8, aa = 1;
  const double width = 4;
  for (int kind = 0; kind < 2; ++kind) {
    render::Scene s = TopDown(res, width, aa);
    s.objects.push_back(Floor(10, 0, Rgb(0.5, 0.5, 0.5)));
    render::Light l;
    const Vec3 a(-2, 0.3, 2.5), b(2.5, -0.2, 2.5);
    if (kind == 0) {
      l.type = render::LightType::kLinear;
      l.a = a;
      l.b = b;
    } else {
      l.type = render::LightType::kPoint;
      l.position = a;
    }
    l.intensity = Rgb(3, 3, 3);
    s.lights.push_back(l);
    auto img = render::Render(s);
    ASSERT_TRUE(img.ok());
    for (int y = 0; y < res; ++y)
      for (int x = 0; x < res; ++x) {
        const Vec3 p = SubSample(x, y, 0, 0, res, width, aa);
        double e;
        if (kind == 0) {
          const Vec3 u = (b - a).normalized();
          const double ts = (p - a).dot(u);
          const Vec3 w = a + ts * u - p;
          const double h = w.norm();
          auto prim = [&](double t) {
            const double tau = t - ts;
            return w.z() * tau / (h * h * std::sqrt(h * h + tau * tau)) - u.z() / std::sqrt(h * h + tau * tau);
          };
          e = prim((b - a).norm()) - prim(0);
        } else {
          const Vec3 w = a - p;
          e = w.z() / w.norm() / w.squaredNorm();
        }
        EXPECT_NEAR(img->at(x, y)[1], 0.5 / kPi * 3 * e, 2e-7 * 0.5 / kPi * 3 * e) << kind;
      }
  }
}

TEST(Renderer, HiddenOccluderConstantMaterialAndBackground) {
  // A box hidden from the camera still shadows the floor; a constant square shows its colour as
  // it is; pixels that see nothing show the background.
  const int res = 32, aa = 1;
  render::Scene s = TopDown(res, 8, aa);
  s.objects.push_back(Floor(2, 0, Rgb(0.5, 0.5, 0.5)));
  render::Object box;
  box.mesh.vertices = {{-0.5, -0.5, 1}, {0.5, -0.5, 1}, {0.5, 0.5, 1}, {-0.5, 0.5, 1}};
  box.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  box.cameraVisible = false;
  s.objects.push_back(box);
  render::Object sign;
  sign.mesh.vertices = {{2.5, 2.5, 0.5}, {3.5, 2.5, 0.5}, {3.5, 3.5, 0.5}, {2.5, 3.5, 0.5}};
  sign.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  sign.material.kind = render::MaterialKind::kConstant;
  sign.material.constant = Rgb(0.25, 0.5, 0.75);
  s.objects.push_back(sign);
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = {{-0.2, -0.2, 5}, {-0.2, 0.2, 5}, {0.2, 0.2, 5}, {0.2, -0.2, 5}};
  l.radiance = Rgb(10, 10, 10);
  s.lights.push_back(l);
  s.settings.background = Rgb(0.125, 0, 0);
  auto img = render::Render(s);
  ASSERT_TRUE(img.ok());
  EXPECT_EQ(img->at(16, 16)[0], 0.0f);  // under the hidden box: umbra, and the box is not seen
  EXPECT_GT(img->at(2 * res / 8 + 1, 16)[0], 0.005f);  // x = −1.75: lit floor (ρ L F ≈ 0.008)
  EXPECT_EQ(img->at(res * 7 / 8, res / 8)[1], 0.5f);    // the constant square at (3, 3)
  EXPECT_EQ(img->at(res - 1, res - 1)[0], 0.125f);      // (3.9, −3.9): nothing, background
}

TEST(Renderer, BufferDoesNotChangeTheImage) {
  render::Scene s;
  s.camera.eye = Vec3(5, -7, 6);
  s.camera.target = Vec3(0, 0, 0.5);
  s.camera.up = Vec3(0, 0, 1);
  s.camera.fovDeg = 40;
  s.camera.width = 48;
  s.camera.height = 36;
  s.objects.push_back(Floor(5, 0, Rgb(0.7, 0.7, 0.7)));
  render::Object box;
  for (int k = 0; k < 8; ++k) box.mesh.vertices.emplace_back(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 2 : 0.01);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    box.mesh.triangles.push_back({f[0], f[1], f[2]});
    box.mesh.triangles.push_back({f[0], f[2], f[3]});
  }
  box.material.specular = Rgb(0.3, 0.3, 0.3);
  box.material.exponent = 20;
  s.objects.push_back(box);
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = {{-1, 2, 5}, {-1, 4, 5}, {1, 4, 5}, {1, 2, 5}};
  l.radiance = Rgb(3, 3, 3);
  s.lights.push_back(l);
  render::Light t;
  t.type = render::LightType::kLinear;
  t.a = Vec3(-3, -2, 4);
  t.b = Vec3(3, -2.5, 4.5);
  t.intensity = Rgb(2, 2, 2);
  s.lights.push_back(t);
  auto a = render::Render(s);
  s.settings.useBuffer = false;
  auto b = render::Render(s);
  ASSERT_TRUE(a.ok() && b.ok());
  double maxd = 0;
  for (size_t k = 0; k < a->rgb.size(); ++k) maxd = std::max(maxd, static_cast<double>(std::fabs(a->rgb[k] - b->rgb[k])));
  EXPECT_LT(maxd, 1e-6);
}

TEST(MonteCarlo, ConvergesToTheExactValue) {
  // Penumbra points under an area and a linear light: the stratified estimator's mean over 200
  // seeds is within 4 standard errors of the exact value (unbiased), and its RMS error falls from
  // 16 to 1024 samples by more than the N^-1/2 of plain Monte Carlo would give (×8).
  render::Scene s;
  s.objects.push_back(Floor(10, 0, Rgb(0.5, 0.5, 0.5)));
  render::Object occ;
  occ.mesh.vertices = {{-0.3, -0.4, 1.5}, {0.9, -0.2, 1.6}, {0.1, 0.8, 1.4}};
  occ.mesh.triangles = {{0, 1, 2}};
  s.objects.push_back(occ);
  render::Light area;
  area.type = render::LightType::kArea;
  area.vertices = {{-1, -1, 4}, {-1, 1, 4}, {1, 1, 4}, {1, -1, 4}};
  area.radiance = Rgb(1, 1, 1);
  render::Light tube;
  tube.type = render::LightType::kLinear;
  tube.a = Vec3(-1.5, 0.1, 4);
  tube.b = Vec3(1.5, -0.1, 4);
  tube.intensity = Rgb(1, 1, 1);
  for (const render::Light& l : {area, tube}) {
    s.lights = {l};
    auto sh = render::Shader::Create(s, true);
    ASSERT_TRUE(sh.ok());
    render::ShadeScratch sc(sh.value()->geometry().size());
    render::Material m;
    m.diffuse = Rgb(1, 1, 1);
    double err16 = 0, err1024 = 0;
    int n = 0;
    for (int k = 0; k < 20; ++k) {
      render::ShadePoint q;
      q.p = Vec3(-0.8 + 0.08 * k, 0.25 - 0.03 * k, 0);
      q.n = Vec3(0, 0, 1);
      q.ownTriangle = 0;
      const double ex = sh.value()->Shade(q, q.n, m, render::ShadeMode::kExact, 1, 0, sc)[0];
      double sum = 0, sum2 = 0;
      const int seeds = 200;
      for (int sd = 0; sd < seeds; ++sd) {
        const double v = sh.value()->Shade(q, q.n, m, render::ShadeMode::kMonteCarlo, 16, 1000 * k + sd, sc)[0];
        sum += v;
        sum2 += v * v;
        err16 += (v - ex) * (v - ex);
      }
      const double mean = sum / seeds, var = std::max(0.0, sum2 / seeds - mean * mean);
      EXPECT_NEAR(mean, ex, 4 * std::sqrt(var / seeds) + 1e-12) << k;
      for (int sd = 0; sd < 20; ++sd) {
        const double v = sh.value()->Shade(q, q.n, m, render::ShadeMode::kMonteCarlo, 1024, 77 * k + sd, sc)[0];
        err1024 += (v - ex) * (v - ex) * (seeds / 20.0);
      }
      ++n;
    }
    EXPECT_GT(err16, 64 * err1024) << "RMS error ratio " << std::sqrt(err16 / err1024);
  }
}

// ------------------------------------------------------------------------------- scene files

const char* kScene = R"(# a test scene
[render]
mode = "mc:16"
aa = 1
background = [0.1, 0.2, 0.3]

[camera]
type = "ortho"
eye = [0, 0, 10]
target = [0, 0, 0]
up = [0, 1, 0]
width = 4
resolution = [8, 6]

[[object]]
name = "floor"
vertices = [[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]]
triangles = [[0, 1, 2], [0, 2, 3]]
diffuse = 0.5
specular = [0.1, 0.2, 0.3]
exponent = 8
transform = { scale = 2, rotate_deg = [0, 0, 90], translate = [1, 0, 0] }

[[object]]
vertices = [[0, 0, 1], [1, 0, 1], [0, 1, 1]]
triangles = [[0, 1, 2]]
constant = [1, 0, 0]
camera_visible = false

[[light]]
type = "area"
vertices = [[-1, -1, 5], [-1, 1, 5], [1, 1, 5], [1, -1, 5]]
radiance = 2

[[light]]
type = "linear"
a = [0, 0, 4]
b = [1, 0, 4]
intensity = [1, 2, 3]

[[light]]
type = "point"
position = [0, 0, 3]
intensity = 5
)";

TEST(SceneFile, ReadsEveryKey) {
  auto s = render::ParseScene(kScene, "test.toml", "");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->settings.mode, render::ShadeMode::kMonteCarlo);
  EXPECT_EQ(s->settings.samples, 16);
  EXPECT_EQ(s->settings.aa, 1);
  EXPECT_EQ(s->camera.type, render::CameraType::kOrtho);
  EXPECT_EQ(s->camera.width, 8);
  EXPECT_EQ(s->camera.height, 6);
  ASSERT_EQ(s->objects.size(), 2u);
  // scale 2, then 90° about z, then +1 in x: (−5, −5) → (−10, −10) → (10, −10) → (11, −10).
  EXPECT_NEAR(s->objects[0].mesh.vertices[0].x(), 11, 1e-12);
  EXPECT_NEAR(s->objects[0].mesh.vertices[0].y(), -10, 1e-12);
  EXPECT_EQ(s->objects[0].material.exponent, 8);
  EXPECT_EQ(s->objects[0].material.specular[2], 0.3);
  EXPECT_FALSE(s->objects[1].cameraVisible);
  EXPECT_EQ(s->objects[1].material.kind, render::MaterialKind::kConstant);
  ASSERT_EQ(s->lights.size(), 3u);
  EXPECT_EQ(s->lights[1].intensity[2], 3);
  EXPECT_EQ(s->lights[2].intensity[0], 5);
  auto img = render::Render(*s);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  EXPECT_EQ(img->width, 8);
}

void ExpectError(const std::string& text, int line, const std::string& words) {
  auto s = render::ParseScene(text, "bad.toml", "");
  ASSERT_FALSE(s.ok()) << "accepted: " << text;
  EXPECT_EQ(s.status().loc().file, "bad.toml");
  EXPECT_EQ(s.status().loc().line, line) << s.status().ToString();
  EXPECT_NE(s.status().message().find(words), std::string::npos) << s.status().ToString();
}

std::string Replace(std::string s, const std::string& a, const std::string& b) {
  const size_t k = s.find(a);
  EXPECT_NE(k, std::string::npos) << a;
  return s.replace(k, a.size(), b);
}

TEST(SceneFile, ErrorsNameTheLine) {
  const std::string ok = kScene;
  ExpectError(Replace(ok, "aa = 1", "aa = 1\nfoo = 2"), 5, "unknown key 'foo'");
  ExpectError(Replace(ok, "mode = \"mc:16\"", "mode = \"mc:0\""), 3, "mc:N");
  ExpectError(Replace(ok, "width = 4", "width = -4"), 12, "width must be > 0");
  ExpectError(Replace(ok, "width = 4", "fov_deg = 30"), 7, "needs 'width'");
  ExpectError(Replace(ok, "resolution = [8, 6]", "resolution = [8]"), 13, "resolution");
  ExpectError(Replace(ok, "diffuse = 0.5", "diffuse = 1.5"), 19, "[0, 1]");
  ExpectError(Replace(ok, "exponent = 8", "exponent = 8.5"), 21, "integer");
  ExpectError(Replace(ok, "[[0, 1, 2]]\nconstant", "[[0, 1, 7]]\nconstant"), 26, "out of range");
  ExpectError(Replace(ok, "[1, 1, 5], [1, -1, 5]]", "[1, 1, 5.5], [1, -1, 5]]"), 32, "not planar");
  ExpectError(Replace(ok, "type = \"point\"", "type = \"spot\""), 42, "light type");
  ExpectError(Replace(ok, "b = [1, 0, 4]", "b = [0, 0, 4]"), 38, "a != b");
  ExpectError(Replace(ok, "target = [0, 0, 0]", "target = [0, 0, 10]"), 10, "target equals eye");
  ExpectError("[camera\n", 1, "");  // TOML syntax
  ExpectError(Replace(ok, "vertices = [[0, 0, 1]", "mesh = \"nowhere.stl\"\nvertices = [[0, 0, 1]"), 25, "either 'mesh'");
  auto missing = render::ParseScene(Replace(ok, "vertices = [[0, 0, 1], [1, 0, 1], [0, 1, 1]]\ntriangles = [[0, 1, 2]]", "mesh = \"nowhere.stl\""), "bad.toml", "/tmp");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), gbuf::ErrorCode::kFileOpen) << missing.status().ToString();
  EXPECT_EQ(missing.status().loc().line, 25);
}

TEST(SceneFile, MeshFilesAndModes) {
  const std::string dir = TempDir();
  {
    std::ofstream f(dir + "/tri.obj");
    f << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  }
  const std::string text = Replace(kScene, "vertices = [[0, 0, 1], [1, 0, 1], [0, 1, 1]]\ntriangles = [[0, 1, 2]]", "mesh = \"tri.obj\"");
  {
    std::ofstream f(dir + "/scene.toml");
    f << text;
  }
  auto s = render::ReadScene(dir + "/scene.toml");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->objects[1].mesh.triangles.size(), 1u);
  render::RenderSettings rs;
  EXPECT_TRUE(render::ParseShadeMode("exact", rs).ok());
  EXPECT_EQ(rs.mode, render::ShadeMode::kExact);
  EXPECT_TRUE(render::ParseShadeMode("mc:256", rs).ok());
  EXPECT_EQ(rs.samples, 256);
  EXPECT_FALSE(render::ParseShadeMode("mc:", rs).ok());
  EXPECT_FALSE(render::ParseShadeMode("mc:12x", rs).ok());
  EXPECT_FALSE(render::ParseShadeMode("fast", rs).ok());
  std::filesystem::remove_all(dir);
}

// ------------------------------------------------------------------------------------ images

TEST(ImageOutput, ExrPfmRoundTripAndPngToneMap) {
  render::Image img;
  img.width = 3;
  img.height = 2;
  img.rgb = {0.0f, 0.5f, 1.0f, 2.0f, 1e-3f, 0.25f, 100.0f, 0.18f, 0.0031308f, 0.7f, 0.3f, 1e-8f,
             3.5f, 0.01f, 0.02f, 65504.0f, 1e6f, 0.125f};
  const std::string dir = TempDir();
  for (const char* ext : {".exr", ".pfm"}) {
    const std::string path = dir + "/img" + ext;
    const gbuf::Status w = render::WriteImage(img, path);
    ASSERT_TRUE(w.ok()) << w.ToString();
    auto back = render::ReadImage(path);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ASSERT_EQ(back->width, 3);
    ASSERT_EQ(back->height, 2);
    for (size_t k = 0; k < img.rgb.size(); ++k) EXPECT_EQ(back->rgb[k], img.rgb[k]) << ext << " " << k;
  }
  // sRGB OETF: 0.5 → 1.055·0.5^(1/2.4) − 0.055 = 0.7354 → 188; 0.001 → 12.92e-3 → 3; clipped ≥ 1.
  EXPECT_EQ(render::ToneMap8(0.5, 0), 188);
  EXPECT_EQ(render::ToneMap8(0.25, 1), 188);  // one stop up
  EXPECT_EQ(render::ToneMap8(0.001, 0), 3);
  EXPECT_EQ(render::ToneMap8(2.0, 0), 255);
  EXPECT_EQ(render::ToneMap8(-1.0, 0), 0);
  ASSERT_TRUE(render::WriteImage(img, dir + "/img.png", 0).ok());
  EXPECT_TRUE(std::filesystem::exists(dir + "/img.png"));
  EXPECT_FALSE(render::WriteImage(img, dir + "/img.bmpx").ok());
  EXPECT_FALSE(render::WriteImage(img, dir + "/no/such/dir/img.exr").ok());
  std::filesystem::remove_all(dir);
}

// ------------------------------------------------------------------------ height field, preview

TEST(Heightfield, ClosedSolidWithTheRightVolume) {
  // z = 1 + 0.2 x − 0.1 y over the samples (a plane: the triangulated top is exact); the volume
  // down to floor 0 is the integral of z over the samples' rectangle.
  const gbuf::Grid g{0, 0, 0.5, 9, 7};
  gbuf::Raster<double> z(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) z.at(i, j) = 1 + 0.2 * g.cx(i) - 0.1 * g.cy(j);
  auto m = render::HeightfieldSolid(z, 0, -1e300);
  ASSERT_TRUE(m.ok());
  const gbuf::MeshStats st = gbuf::AnalyzeMesh(*m);
  EXPECT_TRUE(st.closed());
  EXPECT_EQ(st.inconsistentEdges, 0);
  double vol = 0;
  for (const auto& t : m->triangles) vol += m->vertices[t[0]].dot(m->vertices[t[1]].cross(m->vertices[t[2]])) / 6;
  const double x0 = g.cx(0), x1 = g.cx(8), y0 = g.cy(0), y1 = g.cy(6);
  const double ref = (x1 - x0) * (y1 - y0) * (1 + 0.1 * (x0 + x1) - 0.05 * (y0 + y1));
  EXPECT_NEAR(vol, ref, 1e-12);
  EXPECT_FALSE(render::HeightfieldSolid(z, 2, -1e300).ok());  // floor above the samples
}

TEST(Preview, LightStrengthShowsTheAlbedo) {
  // The key light is scaled so a surface at the part's centre turned to it shows its albedo;
  // the fill (at the eye) so one turned to the eye shows fill × albedo.
  gbuf::Mesh part;
  part.vertices = {{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}, {5, 5, 8}};
  part.triangles = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}, {0, 2, 1}, {0, 3, 2}};
  const Vec3 c(5, 5, 4);
  for (auto kind : {render::PreviewLight::kPanel, render::PreviewLight::kTube, render::PreviewLight::kPoint}) {
    render::PreviewOptions o = render::DefaultPreviewOptions();
    o.light = kind;
    o.width = 40;
    o.height = 30;
    auto s = render::PreviewScene(part, o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    ASSERT_EQ(s->lights.size(), 2u);
    render::Scene bare = *s;
    bare.objects.clear();
    bare.objects.push_back(s->objects.back());  // the floor only: nothing shadows c
    render::Material m;
    m.diffuse = Rgb(0.5, 0.5, 0.5);
    // Toward the key light's centre.
    const render::Light& key = s->lights[0];
    Vec3 lc = key.position;
    if (kind == render::PreviewLight::kPanel) lc = 0.25 * (key.vertices[0] + key.vertices[1] + key.vertices[2] + key.vertices[3]);
    if (kind == render::PreviewLight::kTube) lc = 0.5 * (key.a + key.b);
    for (int which = 0; which < 2; ++which) {
      render::Scene one = bare;
      one.lights = {s->lights[static_cast<size_t>(which)]};
      auto sh = render::Shader::Create(one, true);
      ASSERT_TRUE(sh.ok());
      render::ShadeScratch sc(sh.value()->geometry().size());
      render::ShadePoint q;
      q.p = c;
      q.n = (which == 0 ? lc - c : s->camera.eye - c).normalized();
      const double v = sh.value()->Shade(q, q.n, m, render::ShadeMode::kExact, 1, 0, sc)[0];
      // 1e-7 relative: the shaded point is lifted 1e-9 of the scene off its surface (liftDistance).
      EXPECT_NEAR(v, which == 0 ? 0.5 : 0.5 * o.fill, 1e-7 * v) << static_cast<int>(kind) << " light " << which;
    }
    auto img = render::Render(*s);
    ASSERT_TRUE(img.ok());
    EXPECT_GT(img->at(20, 15).matrix().norm(), 0.05);  // the part is in view and lit
  }
}

}  // namespace
