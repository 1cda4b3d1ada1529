#include "jobs/demo_part.h"

#include <cmath>
#include <utility>
#include <vector>

namespace jobs {

namespace {
constexpr double kWidth = 90, kDepth = 60;
}

double DemoReliefHeight(double x, double y) {
  auto gauss = [](double d2, double sigma) { return std::exp(-d2 / (2 * sigma * sigma)); };
  const double dx1 = x - 28, dy1 = y - 30;
  const double hill = 9.0 * gauss(dx1 * dx1 + dy1 * dy1, 10.0);
  const double dx2 = x - 64, dy2 = y - 30;
  const double r = std::sqrt(dx2 * dx2 + dy2 * dy2);
  const double ring = 4.0 * gauss((r - 13) * (r - 13), 2.5);
  const double dimple = -3.0 * gauss(dx2 * dx2 + dy2 * dy2, 4.0);
  const double waves = 0.6 * std::sin(x / 5.0) * std::cos(y / 6.0);
  return 10.0 + hill + ring + dimple + waves;
}

gbuf::Mesh DemoPart(double cellMm) {
  gbuf::Mesh m;
  const int nx = static_cast<int>(std::lround(kWidth / cellMm));
  const int ny = static_cast<int>(std::lround(kDepth / cellMm));
  auto top = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double x = kWidth * i / nx, y = kDepth * j / ny;
      m.vertices.emplace_back(x, y, DemoReliefHeight(x, y));
    }
  const int nTop = static_cast<int>(m.vertices.size());
  auto bottom = [&](int i, int j) { return nTop + j * (nx + 1) + i; };
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.vertices.emplace_back(kWidth * i / nx, kDepth * j / ny, 0.0);
  // Top: two triangles per cell, counter-clockwise seen from above (normals up); the bottom is
  // the same grid wound the other way (normals down).
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.triangles.push_back({top(i, j), top(i + 1, j), top(i + 1, j + 1)});
      m.triangles.push_back({top(i, j), top(i + 1, j + 1), top(i, j + 1)});
      m.triangles.push_back({bottom(i, j), bottom(i + 1, j + 1), bottom(i + 1, j)});
      m.triangles.push_back({bottom(i, j), bottom(i, j + 1), bottom(i + 1, j + 1)});
    }
  // Walls along the border, which runs counter-clockwise seen from above, so that for each
  // border step a→b the quad (a, a', b', b) faces outward.
  std::vector<std::pair<int, int>> border;  // (i, j) grid positions
  for (int i = 0; i < nx; ++i) border.emplace_back(i, 0);
  for (int j = 0; j < ny; ++j) border.emplace_back(nx, j);
  for (int i = nx; i > 0; --i) border.emplace_back(i, ny);
  for (int j = ny; j > 0; --j) border.emplace_back(0, j);
  const size_t nb = border.size();
  for (size_t k = 0; k < nb; ++k) {
    const auto [ia, ja] = border[k];
    const auto [ib, jb] = border[(k + 1) % nb];
    m.triangles.push_back({top(ia, ja), bottom(ia, ja), bottom(ib, jb)});
    m.triangles.push_back({top(ia, ja), bottom(ib, jb), top(ib, jb)});
  }
  return m;
}

}  // namespace jobs
