// Units: gbcam works in millimetres, mm/min, rpm and seconds inside. Convert once, at the edges.
#pragma once

namespace gbuf {

constexpr double kMmPerInch = 25.4;
constexpr double kSecondsPerMinute = 60.0;
constexpr double kPi = 3.14159265358979323846;

constexpr double InchToMm(double in) { return in * kMmPerInch; }
constexpr double MmToInch(double mm) { return mm / kMmPerInch; }
constexpr double DegToRad(double deg) { return deg * (kPi / 180.0); }

}  // namespace gbuf
