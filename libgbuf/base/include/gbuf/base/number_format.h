// Fixed-decimal number formatting for G-code and reports: never exponent notation.
//
// Why not printf("%.4f")? It is locale-dependent and prints "-0.0000". Why not std::to_chars
// shortest? It may print "8e-04", which many controllers read as 8. Here a value is rounded
// half away from zero to `decimals` places on an integer, and printed digit by digit.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

namespace gbuf {

struct FixedFormat {
  int decimals = 4;        // digits after the point, 0..9
  bool trimZeros = true;   // "1.5000" -> "1.5", "2.0000" -> "2" (G-code style)
  bool leadingZero = true; // "0.5" rather than ".5"
};

// Largest magnitude FormatFixed accepts: beyond it the scaled integer would not be exact.
constexpr double kMaxFixedMagnitude = 1e12;

// Formats `v`; returns false (and leaves `out` unchanged) for NaN, infinity or |v| too large.
inline bool FormatFixed(double v, const FixedFormat& f, std::string& out) {
  if (!std::isfinite(v) || std::fabs(v) > kMaxFixedMagnitude || f.decimals < 0 || f.decimals > 9)
    return false;
  int64_t scale = 1;
  for (int i = 0; i < f.decimals; ++i) scale *= 10;
  // llround rounds half away from zero. The scaled value must fit an int64 (|v|·10^d < 9.2e18),
  // which the magnitude limit alone does not ensure for d = 9: refuse rather than wrap.
  const long double scaled = static_cast<long double>(v) * scale;
  if (std::fabs(scaled) > 9.2e18L) return false;
  int64_t n = std::llround(scaled);
  const bool neg = n < 0;
  uint64_t u = neg ? static_cast<uint64_t>(-(n + 1)) + 1 : static_cast<uint64_t>(n);
  const uint64_t ip = u / static_cast<uint64_t>(scale);
  uint64_t fp = u % static_cast<uint64_t>(scale);
  std::string s;
  if (neg && u != 0) s += '-';  // never "-0"
  if (ip != 0 || f.leadingZero || fp == 0) s += std::to_string(ip);
  int digits = f.decimals;
  if (f.trimZeros) {
    while (digits > 0 && fp % 10 == 0) {
      fp /= 10;
      --digits;
    }
  }
  if (digits > 0) {
    std::string frac = std::to_string(fp);
    s += '.';
    s.append(static_cast<size_t>(digits) - frac.size(), '0');
    s += frac;
  }
  out = std::move(s);
  return true;
}

inline std::string FormatFixed(double v, int decimals, bool trimZeros = true) {
  std::string s;
  if (!FormatFixed(v, FixedFormat{decimals, trimZeros, true}, s)) return "nan";
  return s;
}

}  // namespace gbuf
