// Volume parts: trilinear sampling, NRRD input/output and the iso-surface renderer.
//
// References are analytic (planes, spheres, the phantom's ellipsoids) or brute force (a
// bisection on Volume::Sample along each ray, independent of the renderer's column march and
// its skip structure). Fixture files go to a folder of their own under testing::TempDir().
#include "gbuf/volume.h"
#include "gbuf/volume_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <queue>
#include <string>
#include <vector>

#include "gbuf/file_io.h"

namespace gbuf {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, removed afterwards.
class TempFolder {
 public:
  TempFolder() {
    const auto* info = testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::path(testing::TempDir()) / ("gbcam_volume_" + std::to_string(::getpid()) + "_" +
                                            info->test_suite_name() + "_" + info->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

std::string ReadBytes(const std::string& path) {
  Expected<std::string> b = ReadFileBytes(path);
  EXPECT_TRUE(b.ok()) << b.status().ToString();
  return b.ok() ? *b : std::string();
}

// Bytes of a value in the given byte order.
template <class T>
std::string Bytes(T v, bool bigEndian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (bigEndian != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
  return std::string(b, sizeof(T));
}

// A volume sampling f(x, y, z) on the given lattice.
template <class F>
Volume SampleField(int nx, int ny, int nz, const Eigen::Vector3d& origin,
                   const Eigen::Vector3d& spacing, F f) {
  Volume v;
  v.nx = nx;
  v.ny = ny;
  v.nz = nz;
  v.origin = origin;
  v.spacing = spacing;
  v.values.resize(static_cast<size_t>(nx) * ny * nz);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        v.values[static_cast<size_t>((k * ny + j) * nx + i)] = static_cast<float>(
            f(origin + Eigen::Vector3d(i * spacing.x(), j * spacing.y(), k * spacing.z())));
  return v;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / std::numbers::pi;
}

Eigen::Vector3d ToVec(const Normal3f& n) { return {n.x, n.y, n.z}; }

// The brute-force reference for one pixel: the highest z on the vertical line through (x, y)
// where Sample ≥ iso, or kNoHit. The march visits every layer of the lattice (8 steps per z
// cell, each an exact binary fraction of the cell) and the interpolant is linear in z between
// two steps (they lie in one cell), so no crossing can fall between steps; then 200 bisection
// steps on the bracketing pair, keeping the end where Sample ≥ iso.
double OracleDepth(const Volume& v, double x, double y) {
  const int steps = 8 * (v.nz - 1);
  auto zAt = [&](int m) { return v.origin.z() + (steps - m) * (v.spacing.z() / 8); };
  if (v.Sample({x, y, zAt(0)}) == kNoHit) return kNoHit;  // outside the lattice
  for (int m = 0; m <= steps; ++m) {
    if (v.Sample({x, y, zAt(m)}) < v.iso) continue;
    if (m == 0) return zAt(0);
    double lo = zAt(m), hi = zAt(m - 1);  // Sample(lo) ≥ iso > Sample(hi)
    for (int it = 0; it < 200 && hi - lo > 0; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (mid <= lo || mid >= hi) break;
      (v.Sample({x, y, mid}) >= v.iso ? lo : hi) = mid;
    }
    return lo;
  }
  return kNoHit;
}

// ---------------------------------------------------------------------------------------------
// Sampling

TEST(VolumeSample, ReproducesSamplesAndTrilinearFunctionsExactly) {
  // A trilinear function f = (1 + x)(2 − y)(0.5 + z) + xyz, with dyadic coefficients on a
  // dyadic lattice: every sample is exact in float, so Sample must reproduce f to rounding
  // (1e-12) anywhere inside, because trilinear interpolation is exact for trilinear functions.
  const auto f = [](const Eigen::Vector3d& p) {
    return (1 + p.x()) * (2 - p.y()) * (0.5 + p.z()) + p.x() * p.y() * p.z();
  };
  const Volume v = SampleField(5, 4, 3, {-1, 0.5, -0.25}, {0.5, 0.25, 0.5}, f);
  for (int k = 0; k < v.nz; ++k)
    for (int j = 0; j < v.ny; ++j)
      for (int i = 0; i < v.nx; ++i) {
        const Eigen::Vector3d p =
            v.origin + Eigen::Vector3d(i * v.spacing.x(), j * v.spacing.y(), k * v.spacing.z());
        EXPECT_EQ(v.Sample(p), v.at(i, j, k)) << i << " " << j << " " << k;
      }
  for (int s = 0; s < 200; ++s) {
    const Eigen::Vector3d p(-1 + 2.0 * ((s * 37) % 101) / 100, 0.5 + 0.75 * ((s * 53) % 97) / 96,
                            -0.25 + 1.0 * ((s * 29) % 89) / 88);
    EXPECT_NEAR(v.Sample(p), f(p), 1e-12) << p.transpose();
  }
  // Outside the closed lattice box: −∞ (empty), also just past a face.
  EXPECT_EQ(v.Sample({-1.0000001, 1, 0}), kNoHit);
  EXPECT_EQ(v.Sample({0, 1, 0.75 + 1e-9}), kNoHit);
  EXPECT_EQ(v.Sample({std::nan(""), 1, 0}), kNoHit);
  EXPECT_EQ(Volume{}.Sample({0, 0, 0}), kNoHit);

  const Bbox3 b = v.Bounds();
  ASSERT_FALSE(b.empty);
  EXPECT_EQ(b.min, Eigen::Vector3d(-1, 0.5, -0.25));
  EXPECT_EQ(b.max, Eigen::Vector3d(1, 1.25, 0.75));
  EXPECT_TRUE(Volume{}.Bounds().empty);
}

TEST(VolumeSample, GradientMatchesCentralDifferences) {
  // Inside a cell the interpolant is linear in each coordinate separately, so a central
  // difference along one axis is exact up to rounding: |error| ≲ 4·ε·|f|/δ ≈ 1e-11 for
  // |f| ≤ 10 and δ = 1e-4 mm. Tolerance 1e-8 (value per mm).
  uint32_t seed = 12345;
  auto rnd = [&] {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<double>(seed >> 8) / (1 << 24);
  };
  const Volume v = SampleField(6, 5, 4, {0.3, -0.7, 1.1}, {0.8, 0.6, 1.3},
                               [&](const Eigen::Vector3d&) { return 10 * rnd() - 5; });
  const double d = 1e-4;
  for (int s = 0; s < 300; ++s) {
    // A point at least d inside its cell along every axis.
    const Eigen::Vector3d cell(std::floor(rnd() * (v.nx - 1)), std::floor(rnd() * (v.ny - 1)),
                               std::floor(rnd() * (v.nz - 1)));
    const Eigen::Vector3d frac(0.01 + 0.98 * rnd(), 0.01 + 0.98 * rnd(), 0.01 + 0.98 * rnd());
    const Eigen::Vector3d p = v.origin + (cell + frac).cwiseProduct(v.spacing);
    const Eigen::Vector3d g = v.Gradient(p);
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      e[a] = d;
      EXPECT_NEAR(g[a], (v.Sample(p + e) - v.Sample(p - e)) / (2 * d), 1e-8)
          << "axis " << a << " at " << p.transpose();
    }
  }
  EXPECT_EQ(v.Gradient({-5, 0, 0}), Eigen::Vector3d(0, 0, 0));  // outside
}

// ---------------------------------------------------------------------------------------------
// Rendering

TEST(RenderVolume, TiltedPlaneIsExact) {
  // f = 1.5 + 0.25 x + 0.125 y − z is trilinear, and its samples on this dyadic lattice are
  // exact floats: the interpolant is f itself, so the surface z = 1.5 + 0.25 x + 0.125 y is
  // found to rounding (1e-12 mm) and the normal is −∇f/|∇f| = (−0.25, −0.125, 1)/|·| up to the
  // float storage of the normal plane (1e-6).
  const auto f = [](const Eigen::Vector3d& p) {
    return 1.5 + 0.25 * p.x() + 0.125 * p.y() - p.z();
  };
  Volume v = SampleField(17, 25, 17, {-4, -3, -2}, {0.5, 0.25, 0.5}, f);
  v.iso = 0;
  // Pitch 0.3 mm, wider than the lattice in x (pixels outside it must stay empty).
  const Grid grid = Grid::FromSampleOrigin(-4.45, -2.95, 0.3, 31, 20);
  VolumeRenderStats st;
  const GBuffer b = RenderVolume(v, grid, 7, &st);
  const Eigen::Vector3d nRef = Eigen::Vector3d(-0.25, -0.125, 1).normalized();
  int64_t inside = 0;
  for (int j = 0; j < grid.ny; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const double x = grid.cx(i), y = grid.cy(j);
      if (x < -4 || x > 4 || y < -3 || y > 3) {
        EXPECT_EQ(b.depth.at(i, j), kNoHit);
        EXPECT_EQ(b.object.at(i, j), kNoObject);
        EXPECT_EQ(b.face.at(i, j), kNoObject);
        EXPECT_EQ(ToVec(b.normal.at(i, j)), Eigen::Vector3d(0, 0, 0));
        continue;
      }
      ++inside;
      const double z = b.depth.at(i, j);
      ASSERT_NEAR(z, 1.5 + 0.25 * x + 0.125 * y, 1e-12) << i << " " << j;
      EXPECT_LT(AngleDeg(ToVec(b.normal.at(i, j)), nRef), 1e-4);
      EXPECT_EQ(b.object.at(i, j), 7);
      // The face is the lowest corner of the cell that holds (x, y, z), up to the rounding of
      // (coordinate − origin) / spacing for points on a cell face (1e-12 mm).
      const int32_t face = b.face.at(i, j);
      ASSERT_GE(face, 0);
      const int ci = face % v.nx, cj = (face / v.nx) % v.ny, ck = face / (v.nx * v.ny);
      EXPECT_LE(v.origin.x() + ci * 0.5, x + 1e-12);
      EXPECT_GE(v.origin.x() + (ci + 1) * 0.5, x - 1e-12);
      EXPECT_LE(v.origin.y() + cj * 0.25, y + 1e-12);
      EXPECT_GE(v.origin.y() + (cj + 1) * 0.25, y - 1e-12);
      EXPECT_LE(v.origin.z() + ck * 0.5, z + 1e-12);
      EXPECT_GE(v.origin.z() + (ck + 1) * 0.5, z - 1e-12);
    }
  EXPECT_GT(inside, 0);
  EXPECT_LT(inside, grid.size());
  EXPECT_EQ(st.pixels, grid.size());
  EXPECT_EQ(st.pixelsHit, inside);
}

TEST(RenderVolume, SphereMatchesOracleAndAnalyticBound) {
  // f = R − |p − c| sampled with spacing h = 0.5 mm; R = 9 mm, c off the lattice.
  //
  // Depth vs the analytic sphere. Trilinear interpolation errs by at most Σᵢ hᵢ²/8·max|∂ᵢ²f|;
  // the Hessian of f is −(I − n nᵀ)/r, so |∂ᵢ²f| ≤ 1/r with r ≥ R − √3 h in any cell the
  // surface crosses: e ≤ (3h²/8)/(R − √3h) = 0.0115. Where the analytic normal has n_z ≥ 0.5,
  // f falls along the ray with slope ≥ 0.5 − δ/r, so the depth errs by δ ≤ e/0.45 = 0.026 mm
  // (plus float storage of the samples, < 1e-5).
  //
  // Normal vs the analytic one: in a cell, ∂I/∂x is a blend of divided differences f_x(ξ), off
  // p by at most h·Σⱼ|∂x∂ⱼ f| ≤ 1.37 h/r per component (max over unit n of (1 − a²) + |a|·√2·
  // √(1 − a²)), so |∇I − ∇f| ≤ √3·1.37 h/r = 0.146 and the angle ≤ asin(0.146) = 8.4°.
  //
  // Depth vs the brute-force oracle (bisection on Sample): the same interpolant, so they agree
  // to 1e-9 mm on every pixel, and hit the same pixels.
  const double R = 9, h = 0.5;
  const Eigen::Vector3d c(0.3, -0.2, 0.1);
  Volume v = SampleField(49, 49, 49, {-12, -12, -12}, {h, h, h},
                         [&](const Eigen::Vector3d& p) { return R - (p - c).norm(); });
  v.iso = 0;
  const Grid grid = Grid::FromSampleOrigin(-11, -11, 0.37, 60, 60);
  VolumeRenderStats st;
  const GBuffer b = RenderVolume(v, grid, 3, &st);

  const double r = R - std::sqrt(3.0) * h;
  const double depthTol = (3 * h * h / 8) / r / 0.45 + 1e-5;
  const double angleTol = std::asin(std::sqrt(3.0) * 1.37 * h / r) * 180 / std::numbers::pi;
  int64_t checked = 0, hits = 0;
  double worstDepth = 0, worstAngle = 0;
  for (int j = 0; j < grid.ny; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const double x = grid.cx(i), y = grid.cy(j);
      const double oracle = OracleDepth(v, x, y);
      ASSERT_EQ(b.hit(i, j), oracle != kNoHit) << i << " " << j;
      if (!b.hit(i, j)) continue;
      ++hits;
      EXPECT_NEAR(b.depth.at(i, j), oracle, 1e-9) << i << " " << j;
      const double rho2 = (x - c.x()) * (x - c.x()) + (y - c.y()) * (y - c.y());
      const double zTop = c.z() + std::sqrt(std::max(0.0, R * R - rho2));
      const Eigen::Vector3d nRef = (Eigen::Vector3d(x, y, zTop) - c) / R;
      if (nRef.z() < 0.5 || rho2 > R * R) continue;
      ++checked;
      worstDepth = std::max(worstDepth, std::fabs(b.depth.at(i, j) - zTop));
      worstAngle = std::max(worstAngle, AngleDeg(ToVec(b.normal.at(i, j)), nRef));
    }
  EXPECT_LE(worstDepth, depthTol);
  EXPECT_LE(worstAngle, angleTol);
  EXPECT_GT(checked, 1000);
  EXPECT_EQ(st.pixelsHit, hits);
  std::printf(
      "sphere: %lld pixels checked, depth error %.4g mm (bound %.4g), normal %.3g deg "
      "(bound %.3g), %lld cells visited for %lld pixels\n",
      static_cast<long long>(checked), worstDepth, depthTol, worstAngle, angleTol,
      static_cast<long long>(st.cellsVisited), static_cast<long long>(st.pixels));
  // The march starts just above the highest sample ≥ iso of its four columns: a few cells per
  // hit ray instead of the nz − 1 = 48 a full march would take.
  EXPECT_LT(st.cellsVisited, 4 * st.pixels);
}

// The conservative max plane against a brute-force max over each pixel cell: the oracle depth on
// a 9 × 9 lattice of points across the closed cell (corners included) never exceeds depthHi, and
// where the cell holds no lattice line (pitch 0.23 < spacing 0.5, most cells) depthHi equals the
// highest of its four corners' oracle depths to 1e-9 (the max is at a corner, exactly).
TEST(RenderVolume, ConservativeMaxPlaneBoundsEveryCellAndIsTight) {
  const double R = 6, h = 0.5;
  const Eigen::Vector3d c(0.3, -0.2, 0.1);
  Volume v = SampleField(33, 33, 33, {-8, -8, -8}, {h, h, h},
                         [&](const Eigen::Vector3d& p) { return R - (p - c).norm(); });
  v.iso = 0;
  for (double pitch : {0.23, 1.3}) {  // finer than the lattice, and coarser (lattice lines inside)
    const Grid grid = Grid::FromSampleOrigin(-7, -7, pitch, static_cast<int>(14 / pitch), static_cast<int>(14 / pitch));
    GBuffer b = RenderVolume(v, grid);
    RenderVolumeConservativeMaxInto(v, b);
    int64_t tight = 0, checked = 0;
    for (int j = 0; j < grid.ny; ++j)
      for (int i = 0; i < grid.nx; ++i) {
        const double x0 = grid.x0 + i * pitch, y0 = grid.y0 + j * pitch;
        double mx = kNoHit, corners = kNoHit;
        for (int a = 0; a <= 8; ++a)
          for (int q = 0; q <= 8; ++q) {
            const double d = OracleDepth(v, x0 + a * pitch / 8, y0 + q * pitch / 8);
            mx = std::max(mx, d);
            if ((a == 0 || a == 8) && (q == 0 || q == 8)) corners = std::max(corners, d);
          }
        const double hi = b.depthHi.at(i, j);
        if (mx == kNoHit) continue;
        ++checked;
        ASSERT_NE(hi, kNoHit) << i << " " << j;
        EXPECT_GE(hi, mx) << "pitch " << pitch << " at " << i << " " << j;
        EXPECT_GE(hi, b.depth.at(i, j));
        if (pitch < h && std::floor((x0 + 8) / h) == std::floor((x0 + pitch + 8) / h) &&
            std::floor((y0 + 8) / h) == std::floor((y0 + pitch + 8) / h) && corners != kNoHit) {
          EXPECT_NEAR(hi, corners, 1e-8);
          ++tight;
        }
      }
    EXPECT_GT(checked, 50);
    if (pitch < h) {
      EXPECT_GT(tight, checked / 4);
    }
  }
}

TEST(RenderVolume, SolidAtTheTopOfTheLattice) {
  // The field is ≥ iso at the top layer: the lattice cuts the solid, the surface seen is the
  // lattice's top face (depth = its z exactly, normal +Z).
  Volume v = SampleField(4, 4, 5, {0, 0, -1}, {1, 1, 0.75},
                         [](const Eigen::Vector3d& p) { return 2 + 0.1 * p.x() - 0.2 * p.z(); });
  v.iso = 0.5;
  const GBuffer b = RenderVolume(v, Grid::FromSampleOrigin(0.25, 0.25, 0.5, 6, 6), 1);
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(b.depth.at(i, j), -1 + 4 * 0.75);
      EXPECT_EQ(ToVec(b.normal.at(i, j)), Eigen::Vector3d(0, 0, 1));
    }
  // One layer only: a hit is the layer itself.
  Volume flat =
      SampleField(3, 3, 1, {0, 0, 2.5}, {1, 1, 1}, [](const Eigen::Vector3d& p) { return p.x(); });
  flat.iso = 1;
  const GBuffer bf = RenderVolume(flat, Grid::FromSampleOrigin(0, 0, 0.5, 5, 1));
  for (int i = 0; i < 5; ++i) EXPECT_EQ(bf.depth.at(i, 0), i >= 2 ? 2.5 : kNoHit) << i;
}

TEST(RenderVolume, EmptyVolumeOrGridGivesEmptyBuffer) {
  VolumeRenderStats st;
  const Grid grid = Grid::FromSampleOrigin(0, 0, 1, 3, 2);
  const GBuffer b = RenderVolume(Volume{}, grid, 0, &st);
  EXPECT_EQ(st.pixels, 6);
  EXPECT_EQ(st.pixelsHit, 0);
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 3; ++i) EXPECT_FALSE(b.hit(i, j));
  // A field below iso everywhere: every column is skipped, no cell visited.
  Volume low = SampleField(4, 4, 4, {0, 0, 0}, {1, 1, 1}, [](const Eigen::Vector3d&) { return 0; });
  const GBuffer bl = RenderVolume(low, grid, 0, &st);
  EXPECT_EQ(st.pixelsHit, 0);
  EXPECT_EQ(st.cellsVisited, 0);
}

// ---------------------------------------------------------------------------------------------
// NRRD

TEST(Nrrd, RoundTripRawAndGzipBitForBit) {
  TempFolder dir;
  Volume v;
  v.nx = 5;
  v.ny = 4;
  v.nz = 3;
  v.origin = {-1.1, 2.3e-3, 1e5 / 3};
  v.spacing = {0.1, 0.7, 1 / 3.0};
  uint32_t seed = 7;
  for (int s = 0; s < v.nx * v.ny * v.nz; ++s) {
    seed = seed * 1664525u + 1013904223u;
    v.values.push_back(static_cast<float>(static_cast<int32_t>(seed)) * 1e-7f);
  }
  // Edge values: signed zero, a subnormal, the largest float.
  v.values[0] = -0.0f;
  v.values[1] = 1e-40f;
  v.values[2] = std::numeric_limits<float>::max();
  v.values[3] = -std::numeric_limits<float>::max();
  for (bool gzip : {false, true}) {
    const std::string path = dir / (gzip ? "v_gzip.nrrd" : "v_raw.nrrd");
    ASSERT_TRUE(WriteNrrd(v, path, gzip).ok());
    Expected<Volume> r = ReadNrrd(path);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->nx, v.nx);
    EXPECT_EQ(r->ny, v.ny);
    EXPECT_EQ(r->nz, v.nz);
    EXPECT_EQ(r->origin, v.origin);  // exact: written in shortest round-trip form
    EXPECT_EQ(r->spacing, v.spacing);
    ASSERT_EQ(r->values.size(), v.values.size());
    EXPECT_EQ(std::memcmp(r->values.data(), v.values.data(), v.values.size() * sizeof(float)), 0);
    EXPECT_EQ(r->source, path);
    const std::string bytes = ReadBytes(path);
    const size_t blank = bytes.find("\n\n");
    ASSERT_NE(blank, std::string::npos);
    if (gzip) {
      EXPECT_EQ(bytes.substr(blank + 2, 2), "\x1f\x8b");  // gzip magic after the header
    } else {
      EXPECT_EQ(bytes.size(), blank + 2 + v.values.size() * sizeof(float));
    }
  }
  // No temporary file left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 2);
}

TEST(Nrrd, ReadsBigEndianInt16WithSpacings) {
  TempFolder dir;
  std::string f =
      "NRRD0004\n# hand-written: big-endian int16\ntype: short\ndimension: 3\nsizes: 3 2 2\n"
      "endian: big\nencoding: raw\nspacings: 0.5 1.25 2\nspace origin: (1,-2,3)\n\n";
  const auto value = [](int i, int j, int k) {
    return static_cast<int16_t>(-300 + 100 * i + 17 * j - 1000 * k);
  };
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 3; ++i) f += Bytes(value(i, j, k), true);
  const std::string path = dir / "be.nrrd";
  WriteBytes(path, f);
  Expected<Volume> r = ReadNrrd(path);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->nx, 3);
  EXPECT_EQ(r->ny, 2);
  EXPECT_EQ(r->nz, 2);
  EXPECT_EQ(r->spacing, Eigen::Vector3d(0.5, 1.25, 2));
  EXPECT_EQ(r->origin, Eigen::Vector3d(1, -2, 3));
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 3; ++i) EXPECT_EQ(r->at(i, j, k), value(i, j, k)) << i << j << k;
  EXPECT_EQ(r->iso, Volume{}.iso);  // NRRD holds no iso-value
}

TEST(Nrrd, ReadsGzipUint8WithPermutedAndReversedSpaceDirections) {
  // 24 bytes 10, 11, ..., 33 in file order (axis 0 fastest), gzip-compressed by Python's
  // gzip.compress(..., mtime=0). Axis 0 runs along −Y (2 mm), axis 1 along +X (1.5 mm),
  // axis 2 along +Z (0.5 mm); the reader reorders to x fastest with positive spacings.
  const unsigned char gz[] = {0x1f, 0x8b, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x03, 0xe3,
                              0xe2, 0xe6, 0xe1, 0xe5, 0xe3, 0x17, 0x10, 0x14, 0x12, 0x16, 0x11,
                              0x15, 0x13, 0x97, 0x90, 0x94, 0x92, 0x96, 0x91, 0x95, 0x93, 0x57,
                              0x50, 0x04, 0x00, 0x58, 0xc8, 0x60, 0xdf, 0x18, 0x00, 0x00, 0x00};
  TempFolder dir;
  const std::string path = dir / "u8.nrrd";
  WriteBytes(path,
             "NRRD0005\r\ntype: uint8\r\ndimension: 3\r\nspace: left-posterior-superior\r\n"
             "sizes: 2 3 4\r\nspace directions: (0,-2,0) (1.5, 0, 0) (0,0,0.5)\r\n"
             "space origin: (10,20,30)\r\nkinds: domain domain domain\r\n# a comment\r\n"
             "my key:=my: value\r\nencoding: gz\r\n\r\n" +
                 std::string(reinterpret_cast<const char*>(gz), sizeof gz));
  Expected<Volume> r = ReadNrrd(path);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->nx, 3);
  EXPECT_EQ(r->ny, 2);
  EXPECT_EQ(r->nz, 4);
  EXPECT_EQ(r->spacing, Eigen::Vector3d(1.5, 2, 0.5));
  EXPECT_EQ(r->origin, Eigen::Vector3d(10, 18, 30));  // file sample (1, 0, 0) is world (0, 0, 0)
  const Eigen::Vector3d o(10, 20, 30), d0(0, -2, 0), d1(1.5, 0, 0), d2(0, 0, 0.5);
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 2; ++a) {
        const double value = 10 + a + 2 * b + 6 * c;
        EXPECT_EQ(r->Sample(o + a * d0 + b * d1 + c * d2), value) << a << b << c;
        EXPECT_EQ(r->at(b, 1 - a, c), value);
      }
}

TEST(Nrrd, ReadsDetachedHeaders) {
  TempFolder dir;
  fs::create_directories(dir.path() / "sub");
  std::string data;
  for (int s = 0; s < 8; ++s) data += Bytes(static_cast<uint16_t>(1000 * s + 7), false);
  const std::string head =
      "NRRD0004\ntype: unsigned short\ndimension: 3\nsizes: 2 2 2\nendian: little\n"
      "encoding: raw\nspacings: 1 1 1\n";
  // 1. `data file` relative to the header's folder (not to the working directory); the header
  //    ends at the end of the file, without a blank line.
  WriteBytes(dir / "sub/data.raw", data);
  WriteBytes(dir / "a.nhdr", head + "data file: sub/data.raw\n");
  // 2. `byte skip: -1`: the samples are the last bytes of the file.
  WriteBytes(dir / "skip.raw", "JUNK!" + data);
  WriteBytes(dir / "b.nhdr", head + "byte skip: -1\ndata file: skip.raw\n\n");
  // 3. `line skip`, and an absolute `data file` path.
  WriteBytes(dir / "lines.raw", "a text header\nof two lines\n" + data);
  WriteBytes(dir / "c.nhdr", head + "line skip: 2\ndata file: " + (dir / "lines.raw") + "\n");
  for (const char* name : {"a.nhdr", "b.nhdr", "c.nhdr"}) {
    Expected<Volume> r = ReadNrrd(dir / name);
    ASSERT_TRUE(r.ok()) << name << ": " << r.status().ToString();
    ASSERT_EQ(r->values.size(), 8u);
    for (int s = 0; s < 8; ++s) EXPECT_EQ(r->values[static_cast<size_t>(s)], 1000 * s + 7) << name;
  }
}

// A well-formed float file, one field per line (line n + 1 in the file is lines[n]); tests
// break one thing each.
struct NrrdFixture {
  std::vector<std::string> lines = {"NRRD0004",     "type: float",    "dimension: 3",
                                    "sizes: 2 2 2", "endian: little", "encoding: raw"};
  std::vector<float> samples = std::vector<float>(8, 1.5f);

  std::string Text() const {
    std::string s;
    for (const std::string& l : lines) s += l + "\n";
    s += "\n";
    for (float f : samples) s += Bytes(f, false);
    return s;
  }
};

void ExpectError(const std::string& path, ErrorCode code, int line, const std::string& field) {
  Expected<Volume> r = ReadNrrd(path);
  ASSERT_FALSE(r.ok()) << path;
  const Status& s = r.status();
  EXPECT_EQ(s.code(), code) << s.ToString();
  EXPECT_EQ(s.loc().file, path);
  EXPECT_EQ(s.loc().line, line) << s.ToString();
  EXPECT_NE(s.ToString().find(path + ":" + std::to_string(line) + ": "), std::string::npos)
      << s.ToString();
  EXPECT_NE(s.message().find(field), std::string::npos) << s.ToString();
}

TEST(NrrdErrors, FixtureIsValid) {
  TempFolder dir;
  WriteBytes(dir / "ok.nrrd", NrrdFixture{}.Text());
  Expected<Volume> r = ReadNrrd(dir / "ok.nrrd");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->values, std::vector<float>(8, 1.5f));
}

TEST(NrrdErrors, BadMagic) {
  TempFolder dir;
  NrrdFixture f;
  f.lines[0] = "NRRX0004";
  WriteBytes(dir / "magic.nrrd", f.Text());
  ExpectError(dir / "magic.nrrd", ErrorCode::kUnknownFormat, 1, "NRRD000X");
  f.lines[0] = "NRRD0009";
  WriteBytes(dir / "version.nrrd", f.Text());
  ExpectError(dir / "version.nrrd", ErrorCode::kUnsupported, 1, "version 9");
}

TEST(NrrdErrors, MissingSizes) {
  TempFolder dir;
  NrrdFixture f;
  f.lines.erase(f.lines.begin() + 3);
  WriteBytes(dir / "nosizes.nrrd", f.Text());
  ExpectError(dir / "nosizes.nrrd", ErrorCode::kSyntax, 6, "`sizes`");  // the blank line
}

TEST(NrrdErrors, WrongDimension) {
  TempFolder dir;
  NrrdFixture f;
  f.lines[2] = "dimension: 2";
  f.lines[3] = "sizes: 4 2";
  WriteBytes(dir / "dim.nrrd", f.Text());
  ExpectError(dir / "dim.nrrd", ErrorCode::kUnsupported, 3, "`dimension`");
  f.lines[2] = "dimension: 3";
  WriteBytes(dir / "sizes.nrrd", f.Text());
  ExpectError(dir / "sizes.nrrd", ErrorCode::kSyntax, 4, "`sizes`");
}

TEST(NrrdErrors, UnknownTypeAndEncoding) {
  TempFolder dir;
  NrrdFixture f;
  f.lines[1] = "type: complex64";
  WriteBytes(dir / "type.nrrd", f.Text());
  ExpectError(dir / "type.nrrd", ErrorCode::kUnsupported, 2, "`type`");
  f = NrrdFixture{};
  f.lines[5] = "encoding: zstd";
  WriteBytes(dir / "enc.nrrd", f.Text());
  ExpectError(dir / "enc.nrrd", ErrorCode::kUnsupported, 6, "`encoding`");
}

TEST(NrrdErrors, SyntaxAndUnknownField) {
  TempFolder dir;
  NrrdFixture f;
  f.lines.insert(f.lines.begin() + 2, "colour: red");
  WriteBytes(dir / "field.nrrd", f.Text());
  ExpectError(dir / "field.nrrd", ErrorCode::kSyntax, 3, "`colour`");
  f = NrrdFixture{};
  f.lines.insert(f.lines.begin() + 4, "no colon here");
  WriteBytes(dir / "colon.nrrd", f.Text());
  ExpectError(dir / "colon.nrrd", ErrorCode::kSyntax, 5, "field: value");
  f = NrrdFixture{};
  f.lines.erase(f.lines.begin() + 4);  // float needs `endian`
  WriteBytes(dir / "endian.nrrd", f.Text());
  ExpectError(dir / "endian.nrrd", ErrorCode::kSyntax, 6, "`endian`");
}

TEST(NrrdErrors, TruncatedData) {
  TempFolder dir;
  NrrdFixture f;
  f.samples.pop_back();
  WriteBytes(dir / "short.nrrd", f.Text());
  ExpectError(dir / "short.nrrd", ErrorCode::kTruncated, 4, "`sizes`");  // the sizes line
  f.samples.assign(9, 1.5f);
  WriteBytes(dir / "long.nrrd", f.Text());
  ExpectError(dir / "long.nrrd", ErrorCode::kTruncated, 4, "`sizes`");
  // A gzip stream cut short: before the last samples, and just before its CRC.
  Volume v;
  v.nx = v.ny = v.nz = 4;
  v.values.assign(64, 0.25f);
  ASSERT_TRUE(WriteNrrd(v, dir / "full.nrrd", true).ok());
  const std::string full = ReadBytes(dir / "full.nrrd");
  const int sizesLine = 6;  // WriteNrrd's header: magic, comment, type, dimension, space, sizes
  for (size_t cut : {size_t{4}, size_t{12}}) {
    WriteBytes(dir / "cut.nrrd", full.substr(0, full.size() - cut));
    ExpectError(dir / "cut.nrrd", ErrorCode::kTruncated, sizesLine, "gzip");
  }
  // Header without the blank line and without `data file`: no data at all.
  WriteBytes(dir / "nodata.nrrd",
             "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\n"
             "endian: little\nencoding: raw\n");
  ExpectError(dir / "nodata.nrrd", ErrorCode::kTruncated, 6, "data file");
}

TEST(NrrdErrors, NonFiniteSample) {
  TempFolder dir;
  NrrdFixture f;
  f.samples[5] = std::numeric_limits<float>::quiet_NaN();  // file sample (1, 0, 1)
  WriteBytes(dir / "nan.nrrd", f.Text());
  ExpectError(dir / "nan.nrrd", ErrorCode::kNonFinite, 8, "(1, 0, 1)");  // first data line
  Expected<Volume> r = ReadNrrd(dir / "nan.nrrd");
  EXPECT_NE(r.status().message().find("NaN"), std::string::npos);
  f.samples[5] = std::numeric_limits<float>::infinity();
  WriteBytes(dir / "inf.nrrd", f.Text());
  ExpectError(dir / "inf.nrrd", ErrorCode::kNonFinite, 8, "infinite");
}

TEST(NrrdErrors, ObliqueSpaceDirections) {
  TempFolder dir;
  NrrdFixture f;
  f.lines.push_back("space directions: (1,0.1,0) (0,1,0) (0,0,1)");
  WriteBytes(dir / "oblique.nrrd", f.Text());
  ExpectError(dir / "oblique.nrrd", ErrorCode::kUnsupported, 7, "`space directions`");
  f.lines.back() = "space directions: (1,0,0) (1,0,0) (0,0,1)";  // two axes along x
  WriteBytes(dir / "twice.nrrd", f.Text());
  ExpectError(dir / "twice.nrrd", ErrorCode::kUnsupported, 7, "axis-aligned");
}

TEST(NrrdErrors, MissingFiles) {
  TempFolder dir;
  const std::string none = dir / "none.nrrd";
  Expected<Volume> r = ReadNrrd(none);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kFileOpen);
  EXPECT_NE(r.status().ToString().find(none), std::string::npos);
  // A detached header whose data file is missing: the error points at `data file`.
  WriteBytes(dir / "d.nhdr",
             "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n"
             "data file: gone.raw\n");
  ExpectError(dir / "d.nhdr", ErrorCode::kFileOpen, 6, "gone.raw");
}

// ---------------------------------------------------------------------------------------------
// Phantom

// The phantom's documented proportions (volume.h), for L = sizeMm.
struct SkullShape {
  double L;
  double outerTop() const { return 0.25 * L + 0.42 * L; }
  double innerTop() const { return outerTop() - 0.08 * L; }
  double floorTop() const { return 0.08 * L; }
};

TEST(SkullPhantom, LatticeCoversTheShapeWithMargin) {
  const double L = 200;
  const Volume v = MakeSkullPhantom(96, L);
  EXPECT_EQ(v.iso, 0);
  EXPECT_EQ(v.ny, 96);  // longest axis
  EXPECT_LE(v.nx, v.ny);
  EXPECT_LE(v.nz, v.ny);
  const double h = L / 91;  // the shape spans n − 1 − 4 spacings (2 samples of margin a side)
  EXPECT_NEAR(v.spacing.x(), h, 1e-12);
  EXPECT_EQ(v.spacing.x(), v.spacing.y());
  EXPECT_EQ(v.spacing.x(), v.spacing.z());
  const Bbox3 b = v.Bounds();
  EXPECT_NEAR(b.min.y(), -L / 2 - 2 * h, 1e-9);
  EXPECT_NEAR(b.max.y(), L / 2 + 2 * h, 1e-9);
  EXPECT_NEAR(b.min.x(), -b.max.x(), 1e-9);  // centred in x
  EXPECT_NEAR(b.min.z(), -2 * h, 1e-9);      // base at z = 0
  EXPECT_GE(b.min.x(), -0.38 * L - 3 * h);
  EXPECT_LE(b.min.x(), -0.38 * L - 2 * h);
  EXPECT_GE(b.max.z(), SkullShape{L}.outerTop() + 2 * h);
  EXPECT_LE(b.max.z(), SkullShape{L}.outerTop() + 3 * h);
  // Every sample on the lattice's faces is outside the solid: the surface closes inside.
  for (int k = 0; k < v.nz; ++k)
    for (int j = 0; j < v.ny; ++j)
      for (int i = 0; i < v.nx; ++i) {
        if (i == 0 || j == 0 || k == 0 || i == v.nx - 1 || j == v.ny - 1 || k == v.nz - 1) {
          ASSERT_LT(v.at(i, j, k), 0) << i << " " << j << " " << k;
        }
      }
  EXPECT_EQ(MakeSkullPhantom(96, -1).values.size(), 0u);
  EXPECT_EQ(MakeSkullPhantom(2, 10).ny, 8);
}

TEST(SkullPhantom, CentreLineCrossesShellCavityAndFloor) {
  // Along x = y = 0 going down: air, bone (outer top to inner top), cavity, floor (0.08 L
  // thick), air below the base: 4 crossings. Along this line each ellipsoid term is exactly
  // linear in z, and the blends are inactive (the terms differ by ≥ 0.08 L > 0.015 L), so the
  // only error is the x/y interpolation across the curved surfaces: ≤ h²/8 (κx + κy) with κ
  // the ellipsoid's curvature at its top (a_z/a_x², a_z/a_y²); doubled for the field's
  // non-unit gradient, plus float storage (1e-4 mm). The planes (floor, base) are exact.
  const double L = 200;
  const Volume v = MakeSkullPhantom(96, L);
  const double h = v.spacing.x();
  const auto bound = [&](double az, double ax, double ay) {
    return 2 * h * h / 8 * (az / (ax * ax) + az / (ay * ay)) + 1e-4;
  };
  const SkullShape s{L};
  std::vector<double> crossings;
  std::vector<double> gradZ;
  const int steps = 8 * (v.nz - 1);
  const double top = v.origin.z() + (v.nz - 1) * h;
  double zPrev = top;
  bool prevSolid = v.Sample({0, 0, top}) >= 0;
  for (int m = 1; m <= steps; ++m) {
    const double z = top - m * h / 8;
    const bool solid = v.Sample({0, 0, z}) >= 0;
    if (solid != prevSolid) {
      double lo = z, hi = zPrev;  // bisection for the sign change in [z, zPrev]
      for (int it = 0; it < 100; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((v.Sample({0, 0, mid}) >= 0) == solid ? lo : hi) = mid;
      }
      crossings.push_back(lo);
      gradZ.push_back(v.Gradient({0, 0, 0.5 * (z + zPrev)}).z());
    }
    prevSolid = solid;
    zPrev = z;
  }
  ASSERT_EQ(crossings.size(), 4u);
  EXPECT_NEAR(crossings[0], s.outerTop(), bound(0.42 * L, 0.38 * L, 0.5 * L));
  EXPECT_NEAR(crossings[1], s.innerTop(), bound(0.34 * L, 0.30 * L, 0.42 * L));
  EXPECT_NEAR(crossings[2], s.floorTop(), 1e-4);
  EXPECT_NEAR(crossings[3], 0, 1e-4);
  // The value rises into bone and falls into the cavity: ∂f/∂z < 0 at the tops of solids
  // (outer top, floor top), > 0 at their bottoms (the cavity's roof, the base).
  EXPECT_LT(gradZ[0], 0);
  EXPECT_GT(gradZ[1], 0);
  EXPECT_LT(gradZ[2], 0);
  EXPECT_GT(gradZ[3], 0);
}

TEST(SkullPhantom, CavityIsClosedAndSocketsAreDents) {
  // Flood the outside (samples < 0, 6-connected) from the lattice's faces: it must not reach
  // the cavity, whose samples are < 0 too.
  const double L = 120;
  const Volume v = MakeSkullPhantom(64, L);
  const int64_t n = static_cast<int64_t>(v.nx) * v.ny * v.nz;
  std::vector<char> seen(static_cast<size_t>(n), 0);
  std::queue<int64_t> q;
  auto push = [&](int i, int j, int k) {
    if (i < 0 || j < 0 || k < 0 || i >= v.nx || j >= v.ny || k >= v.nz) return;
    const int64_t id = (static_cast<int64_t>(k) * v.ny + j) * v.nx + i;
    if (seen[static_cast<size_t>(id)] || v.values[static_cast<size_t>(id)] >= 0) return;
    seen[static_cast<size_t>(id)] = 1;
    q.push(id);
  };
  for (int k = 0; k < v.nz; ++k)
    for (int j = 0; j < v.ny; ++j) {
      push(0, j, k);
      push(v.nx - 1, j, k);
    }
  while (!q.empty()) {
    const int64_t id = q.front();
    q.pop();
    const int i = static_cast<int>(id % v.nx), j = static_cast<int>((id / v.nx) % v.ny),
              k = static_cast<int>(id / (static_cast<int64_t>(v.nx) * v.ny));
    push(i - 1, j, k);
    push(i + 1, j, k);
    push(i, j - 1, k);
    push(i, j + 1, k);
    push(i, j, k - 1);
    push(i, j, k + 1);
  }
  const double h = v.spacing.x();
  // The sample nearest the cavity's centre (0, 0, 0.25 L) is empty but not outside.
  const int ic = static_cast<int>(std::lround(-v.origin.x() / h));
  const int jc = static_cast<int>(std::lround(-v.origin.y() / h));
  const int kc = static_cast<int>(std::lround((0.25 * L - v.origin.z()) / h));
  const int64_t centre = (static_cast<int64_t>(kc) * v.ny + jc) * v.nx + ic;
  EXPECT_LT(v.values[static_cast<size_t>(centre)], 0);
  EXPECT_FALSE(seen[static_cast<size_t>(centre)]);
  int64_t cavity = 0;
  for (int64_t id = 0; id < n; ++id)
    cavity += v.values[static_cast<size_t>(id)] < 0 && !seen[static_cast<size_t>(id)];
  EXPECT_GT(cavity, 1000);

  // Eye sockets: 0.03 L inside the outer surface at a socket centre is air (the socket's
  // radius is 0.055 L); at the mirrored point at the back it is bone.
  for (double ex : {-0.14 * L, 0.14 * L}) {
    const double ez = 0.06 * L;
    const double ey =
        0.5 * L * std::sqrt(1 - std::pow(ex / (0.38 * L), 2) - std::pow(ez / (0.42 * L), 2));
    const Eigen::Vector3d e(ex, ey, 0.25 * L + ez), c(0, 0, 0.25 * L);
    const Eigen::Vector3d p = e + 0.03 * L * (c - e).normalized();
    EXPECT_LT(v.Sample(p), 0) << "socket at x = " << ex;
    EXPECT_GT(v.Sample({p.x(), -p.y(), p.z()}), 0) << "back at x = " << ex;
  }
}

TEST(SkullPhantom, RendersTheDomeFromAbove) {
  const double L = 200;
  const Volume v = MakeSkullPhantom(96, L);
  // Pitch 1 mm, a pixel centred on x = y = 0.
  const Grid grid = Grid::FromSampleOrigin(-110, -130, 1, 221, 261);
  VolumeRenderStats st;
  const GBuffer b = RenderVolume(v, grid, 5, &st);
  const int ic = 110, jc = 130;
  ASSERT_EQ(grid.cx(ic), 0);
  ASSERT_EQ(grid.cy(jc), 0);
  // Depth at the centre: the top of the outer ellipsoid, within the bound of the centre-line
  // test; the normal there is +Z, within the interpolated gradient's tilt (1°).
  const double h = v.spacing.x();
  const double az = 0.42 * L, ax = 0.38 * L, ay = 0.5 * L;
  EXPECT_NEAR(b.depth.at(ic, jc), SkullShape{L}.outerTop(),
              2 * h * h / 8 * (az / (ax * ax) + az / (ay * ay)) + 1e-4);
  EXPECT_LT(AngleDeg(ToVec(b.normal.at(ic, jc)), {0, 0, 1}), 1.0);
  EXPECT_EQ(b.object.at(ic, jc), 5);
  // Seen from above, the dome covers the outer ellipse at its widest: π a_x a_y. Each pixel
  // along the outline may go either way: |hits·pitch² − π a_x a_y| ≤ perimeter × pitch
  // (Ramanujan's perimeter).
  const double area = std::numbers::pi * ax * ay;
  const double perim =
      std::numbers::pi * (3 * (ax + ay) - std::sqrt((3 * ax + ay) * (ax + 3 * ay)));
  EXPECT_NEAR(static_cast<double>(st.pixelsHit), area, perim);
  int64_t hits = 0;
  for (int j = 0; j < grid.ny; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      if (!b.hit(i, j)) continue;
      ++hits;
      // Seen from above, every surface point lies within the shape's height.
      EXPECT_GE(b.depth.at(i, j), -1e-9);
      EXPECT_LE(b.depth.at(i, j), SkullShape{L}.outerTop() + h);
    }
  EXPECT_EQ(hits, st.pixelsHit);
  std::printf("phantom %dx%dx%d: %lld of %lld pixels hit, %lld cells visited\n", v.nx, v.ny, v.nz,
              static_cast<long long>(st.pixelsHit), static_cast<long long>(st.pixels),
              static_cast<long long>(st.cellsVisited));
}

}  // namespace
}  // namespace gbuf
