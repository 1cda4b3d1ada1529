#include "cam/cutter.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "gbuf/base/number_format.h"
#include "gbuf/base/units.h"

namespace cam {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

ProfileSegment Line(double rho0, double rho1, double t0, double slope) {
  ProfileSegment s;
  s.kind = ProfileSegment::Kind::kLine;
  s.rho0 = rho0;
  s.rho1 = rho1;
  s.t0 = t0;
  s.slope = slope;
  return s;
}

ProfileSegment ArcSeg(double rho0, double rho1, double rc, double tc, double r) {
  ProfileSegment s;
  s.kind = ProfileSegment::Kind::kArc;
  s.rho0 = rho0;
  s.rho1 = rho1;
  s.rc = rc;
  s.tc = tc;
  s.r = r;
  return s;
}

// Slope at the start (ρ → rho0⁺) and end (ρ → rho1⁻) of a segment; +∞ where an arc turns vertical.
double StartSlope(const ProfileSegment& s) { return s.Slope(s.rho0); }
double EndSlope(const ProfileSegment& s) { return s.Slope(s.rho1); }

}  // namespace

double ProfileSegment::Height(double rho) const {
  if (kind == Kind::kLine) return t0 + slope * (rho - rho0);
  const double d = rho - rc;
  return tc - std::sqrt(std::max(0.0, r * r - d * d));
}

double ProfileSegment::Slope(double rho) const {
  if (kind == Kind::kLine) return slope;
  const double d = rho - rc;
  const double q = r * r - d * d;
  return q > 0 ? d / std::sqrt(q) : (d >= 0 ? kInf : -kInf);
}

Profile Profile::Flat(double radius) {
  Profile p;
  p.radius_ = radius;
  p.segs_ = {Line(0, radius, 0, 0)};
  return p;
}

Profile Profile::Ball(double radius) {
  Profile p;
  p.radius_ = radius;
  p.segs_ = {ArcSeg(0, radius, 0, radius, radius)};
  return p;
}

Profile Profile::Bull(double radius, double corner) {
  if (corner <= 0) return Flat(radius);
  if (corner >= radius) return Ball(radius);
  Profile p;
  p.radius_ = radius;
  const double flat = radius - corner;
  p.segs_ = {Line(0, flat, 0, 0), ArcSeg(flat, radius, flat, corner, corner)};
  return p;
}

Profile Profile::Vee(double radius, double angleDeg, double tipRadius) {
  Profile p;
  p.radius_ = radius;
  const double k = 1.0 / std::tan(gbuf::DegToRad(0.5 * angleDeg));
  if (tipRadius > 0) p.segs_.push_back(Line(0, tipRadius, 0, 0));
  p.segs_.push_back(Line(tipRadius, radius, 0, k));
  return p;
}

Profile Profile::TaperBall(double radius, double halfAngleDeg, double tipRadius) {
  Profile p;
  p.radius_ = radius;
  const double a = gbuf::DegToRad(halfAngleDeg);
  const double rho1 = tipRadius * std::cos(a);
  if (rho1 >= radius) return Ball(radius);
  p.segs_ = {ArcSeg(0, rho1, 0, tipRadius, tipRadius),
             Line(rho1, radius, tipRadius * (1 - std::sin(a)), 1.0 / std::tan(a))};
  return p;
}

double Profile::Height(double rho) const {
  if (rho < 0) rho = -rho;
  if (rho > radius_ || segs_.empty()) return kInf;
  for (const ProfileSegment& s : segs_)
    if (rho <= s.rho1) return s.Height(rho);
  return segs_.back().Height(rho);
}

double Profile::RhoAtSlope(double slope) const {
  for (const ProfileSegment& s : segs_) {
    if (slope <= StartSlope(s)) return s.rho0;  // in the kink before this segment (or at 0)
    if (slope <= EndSlope(s)) {
      if (s.kind == ProfileSegment::Kind::kLine) return s.rho0;
      return s.rc + s.r * slope / std::sqrt(1 + slope * slope);
    }
  }
  return radius_;
}

Profile Profile::Offset(double s) const {
  if (!(s > 0)) return *this;
  Profile p;
  // A kink at (ρk, tk) between slopes k1 < k2 becomes an arc of radius s around it.
  auto kinkArc = [&](double rk, double tk, double k1, double k2) {
    const double a1 = std::atan(k1), a2 = std::isinf(k2) ? gbuf::kPi / 2 : std::atan(k2);
    if (a2 - a1 <= 0) return;
    p.segs_.push_back(ArcSeg(rk + s * std::sin(a1), rk + s * std::sin(a2), rk, tk, s));
  };
  const double k0 = StartSlope(segs_.front());
  if (k0 > 0) kinkArc(0, Height(0), 0, k0);  // the tip of a cone: by symmetry the slope at 0⁻ is −k0
  for (size_t i = 0; i < segs_.size(); ++i) {
    const ProfileSegment& g = segs_[i];
    if (g.kind == ProfileSegment::Kind::kLine) {
      const double c = 1 / std::sqrt(1 + g.slope * g.slope), sn = g.slope * c;
      p.segs_.push_back(Line(g.rho0 + s * sn, g.rho1 + s * sn, g.t0 - s * c, g.slope));
    } else {
      const double f = (g.r + s) / g.r;
      p.segs_.push_back(ArcSeg(g.rc + (g.rho0 - g.rc) * f, g.rc + (g.rho1 - g.rc) * f, g.rc, g.tc, g.r + s));
    }
    const double kEnd = EndSlope(g);
    const double kNext = i + 1 < segs_.size() ? StartSlope(segs_[i + 1]) : kInf;  // rim: vertical side
    if (kEnd < kNext) kinkArc(g.rho1, g.Height(g.rho1), kEnd, kNext);
  }
  p.radius_ = radius_ + s;
  p.segs_.back().rho1 = p.radius_;  // exact end despite rounding of sin(π/2)
  return p;
}

Profile Profile::Dilate(double delta) const {
  if (!(delta > 0)) return *this;
  if (IsFlat()) {
    Profile f = Flat(radius_ + delta);
    f.segs_[0].t0 = segs_[0].t0;
    return f;
  }
  Profile p;
  p.radius_ = radius_ + delta;
  p.segs_.push_back(Line(0, delta, Height(0), 0));
  for (ProfileSegment g : segs_) {
    g.rho0 += delta;
    g.rho1 += delta;
    if (g.kind == ProfileSegment::Kind::kArc) g.rc += delta;
    p.segs_.push_back(g);
  }
  p.segs_.back().rho1 = p.radius_;
  return p;
}

bool Profile::IsAxisArc(double* rOut, double* tcOut) const {
  if (segs_.size() != 1 || segs_[0].kind != ProfileSegment::Kind::kArc || segs_[0].rc != 0)
    return false;
  if (rOut) *rOut = segs_[0].r;
  if (tcOut) *tcOut = segs_[0].tc;
  return true;
}

bool Profile::IsFlat() const {
  return segs_.size() == 1 && segs_[0].kind == ProfileSegment::Kind::kLine && segs_[0].slope == 0;
}

std::string Cutter::Spec() const {
  const std::string d = gbuf::FormatFixed(diameterMm, 6);
  switch (kind) {
    case CutterKind::kFlat: return "flat:" + d;
    case CutterKind::kBall: return "ball:" + d;
    case CutterKind::kBull: return "bull:" + d + ":" + gbuf::FormatFixed(cornerRadiusMm, 6);
    case CutterKind::kVee: return "vee:" + d + ":" + gbuf::FormatFixed(angleDeg, 6);
    case CutterKind::kTaperBall:
      return "taperball:" + d + ":" + gbuf::FormatFixed(angleDeg, 6) + ":" +
             gbuf::FormatFixed(tipDiameterMm, 6);
  }
  return "?";
}

Cutter MakeFlat(double diameterMm) {
  Cutter c;
  c.kind = CutterKind::kFlat;
  c.diameterMm = diameterMm;
  c.profile = Profile::Flat(0.5 * diameterMm);
  return c;
}

Cutter MakeBall(double diameterMm) {
  Cutter c;
  c.kind = CutterKind::kBall;
  c.diameterMm = diameterMm;
  c.profile = Profile::Ball(0.5 * diameterMm);
  return c;
}

gbuf::Expected<Cutter> ParseToolSpec(std::string_view spec) {
  const std::string usage = " (expected flat:D or ball:D, D the diameter in mm)";
  const size_t colon = spec.find(':');
  if (colon == std::string_view::npos)
    return Status(ErrorCode::kUnknownTool, "tool '" + std::string(spec) + "' has no diameter" + usage);
  const std::string_view kind = spec.substr(0, colon), rest = spec.substr(colon + 1);
  double d = 0;
  auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), d);
  if (ec != std::errc() || ptr != rest.data() + rest.size())
    return Status(ErrorCode::kUnknownTool,
                  "tool '" + std::string(spec) + "': '" + std::string(rest) + "' is not a number" + usage);
  if (!std::isfinite(d) || d <= 0 || d > 1000)
    return Status(ErrorCode::kInvalidArgument,
                  "tool '" + std::string(spec) + "': diameter must be in (0, 1000] mm");
  if (kind == "flat") return MakeFlat(d);
  if (kind == "ball") return MakeBall(d);
  return Status(ErrorCode::kUnknownTool,
                "tool '" + std::string(spec) + "': unknown tool kind '" + std::string(kind) + "'" + usage);
}

}  // namespace cam
