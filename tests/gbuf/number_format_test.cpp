// FormatFixed against printf("%.*f") (an independent implementation) and the cases posts get
// wrong in the wild: exponent notation, "-0", huge and non-finite values.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "gbuf/base/number_format.h"

using gbuf::FixedFormat;
using gbuf::FormatFixed;

namespace {

// printf's rounding of the same double, with "-0.000" folded to "0.000".
std::string Printf(double v, int d) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", d, v);
  std::string s(buf);
  bool allZero = true;
  for (char c : s)
    if (c >= '1' && c <= '9') allZero = false;
  if (allZero && s[0] == '-') s.erase(0, 1);
  return s;
}

}  // namespace

TEST(FormatFixed, NeverUsesExponentNotation) {
  EXPECT_EQ(FormatFixed(0.0008, 4), "0.0008");  // the post bug: "8e-04", read as 8 mm
  EXPECT_EQ(FormatFixed(1e-5, 4), "0");
  EXPECT_EQ(FormatFixed(123456789.0, 3), "123456789");
  EXPECT_EQ(FormatFixed(1e11, 4), "100000000000");
}

TEST(FormatFixed, NoNegativeZeroAndTrimmedZeros) {
  EXPECT_EQ(FormatFixed(-0.0, 4), "0");
  EXPECT_EQ(FormatFixed(-0.00004, 4), "0");
  EXPECT_EQ(FormatFixed(-0.00005, 4), "-0.0001");  // half away from zero (on the binary value)
  EXPECT_EQ(FormatFixed(2.5, 4), "2.5");
  EXPECT_EQ(FormatFixed(-12.0, 4), "-12");
  EXPECT_EQ(FormatFixed(2.5, 4, false), "2.5000");
  std::string s;
  EXPECT_TRUE(gbuf::FormatFixed(0.5, FixedFormat{3, true, false}, s));
  EXPECT_EQ(s, ".5");
}

TEST(FormatFixed, RejectsWhatNoControllerCanRead) {
  std::string s = "unchanged";
  EXPECT_FALSE(gbuf::FormatFixed(std::nan(""), FixedFormat{}, s));
  EXPECT_FALSE(gbuf::FormatFixed(INFINITY, FixedFormat{}, s));
  EXPECT_FALSE(gbuf::FormatFixed(2e12, FixedFormat{}, s));
  EXPECT_FALSE(gbuf::FormatFixed(1e11, FixedFormat{9, true, true}, s));  // 1e20 overflows int64
  EXPECT_EQ(s, "unchanged");
}

// Random values away from rounding ties agree with printf digit for digit.
TEST(FormatFixed, AgreesWithPrintfAwayFromTies) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> mag(-6, 6);
  std::uniform_int_distribution<int> dec(0, 6);
  int checked = 0;
  for (int k = 0; k < 20000; ++k) {
    const double v = (k % 2 ? -1 : 1) * std::pow(10.0, mag(rng));
    const int d = dec(rng);
    const double scaled = v * std::pow(10.0, d);
    if (std::fabs(scaled - std::trunc(scaled)) > 0.499 && std::fabs(scaled - std::trunc(scaled)) < 0.501)
      continue;  // near a tie printf rounds the exact binary value; skip the ambiguous ones
    EXPECT_EQ(FormatFixed(v, d, false), Printf(v, d)) << v << " at " << d << " decimals";
    ++checked;
  }
  EXPECT_GT(checked, 19000);
}
