// Orient2dSign against exact integer arithmetic (__int128) on dyadic coordinates, including the
// near-degenerate cases where the floating-point filter cannot decide.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gbuf/predicates.h"

namespace {

// Coordinates k·2^-52 with |k| < 2^51: exact in double, differences (< 2^52) exact too, and
// products (< 2^104) exact in __int128 on the integers k. With full 53-bit mantissas the naive
// determinant's rounding (~2^-53 of the products) exceeds the signal of nearly collinear points.
int ExactSign(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t cx, int64_t cy) {
  const __int128 l = static_cast<__int128>(bx - ax) * (cy - ay);
  const __int128 r = static_cast<__int128>(by - ay) * (cx - ax);
  return l > r ? 1 : l < r ? -1 : 0;
}

double D(int64_t k) { return std::ldexp(static_cast<double>(k), -52); }

}  // namespace

TEST(Orient2d, MatchesExactArithmeticOnNearlyCollinearPoints) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int64_t> big(-(int64_t{1} << 49), int64_t{1} << 49);
  std::uniform_int_distribution<int64_t> tiny(-2, 2);
  int degenerate = 0, decidedExactly = 0;
  for (int k = 0; k < 200000; ++k) {
    const int64_t ax = big(rng), ay = big(rng);
    const int64_t dx = big(rng) / 2, dy = big(rng) / 2;
    // c on the line a + t·d (t integer in [-4, 4]) plus a perturbation of at most 2 units.
    const int64_t t = static_cast<int64_t>(rng() % 9) - 4;
    const int64_t bx = ax + dx, by = ay + dy;
    const int64_t cx = ax + t * dx + tiny(rng), cy = ay + t * dy + tiny(rng);
    const int want = ExactSign(ax, ay, bx, by, cx, cy);
    const int got = gbuf::Orient2dSign(D(ax), D(ay), D(bx), D(by), D(cx), D(cy));
    ASSERT_EQ(got, want) << k;
    degenerate += want == 0;
    const double det = (D(bx) - D(ax)) * (D(cy) - D(ay)) - (D(by) - D(ay)) * (D(cx) - D(ax));
    decidedExactly += (det > 0) - (det < 0) != want;
  }
  EXPECT_GT(degenerate, 1000);      // exact zeros do occur
  EXPECT_GT(decidedExactly, 100);   // and the naive determinant gets many signs wrong
}

TEST(Orient2d, AntisymmetricAndCyclic) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1e5, 1e5);
  for (int k = 0; k < 10000; ++k) {
    const double ax = u(rng), ay = u(rng), bx = u(rng), by = u(rng);
    const double t = u(rng) / 1e5;
    const double cx = ax + t * (bx - ax), cy = ay + t * (by - ay);  // rounded onto the line
    const int s = gbuf::Orient2dSign(ax, ay, bx, by, cx, cy);
    EXPECT_EQ(gbuf::Orient2dSign(bx, by, ax, ay, cx, cy), -s);
    EXPECT_EQ(gbuf::Orient2dSign(bx, by, cx, cy, ax, ay), s);
  }
}
