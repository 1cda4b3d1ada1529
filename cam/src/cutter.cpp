#include "cam/cutter.h"

#include <algorithm>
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

double Profile::RhoAtSlopeMax(double slope) const {
  for (const ProfileSegment& s : segs_) {
    if (slope < StartSlope(s)) return s.rho0;  // inside the kink before this segment
    if (slope < EndSlope(s)) {                 // strictly inside an arc's range of slopes
      if (s.kind == ProfileSegment::Kind::kLine) return s.rho0;
      return s.rc + s.r * slope / std::sqrt(1 + slope * slope);
    }
  }
  return radius_;  // the rim: beyond the last slope the tool's side takes every slope
}

std::vector<double> Profile::Kinks() const {
  std::vector<double> k;
  if (segs_.empty()) return k;
  if (StartSlope(segs_.front()) > 0) k.push_back(0);
  for (size_t i = 1; i < segs_.size(); ++i)
    if (EndSlope(segs_[i - 1]) < StartSlope(segs_[i])) k.push_back(segs_[i].rho0);
  if (std::isfinite(EndSlope(segs_.back()))) k.push_back(radius_);
  return k;
}

double Profile::RhoAtHeight(double h) const {
  if (segs_.empty()) return 0;
  if (h <= Height(0)) return 0;
  for (const ProfileSegment& g : segs_) {
    if (h > g.Height(g.rho1)) continue;
    if (g.kind == ProfileSegment::Kind::kLine)
      return g.slope > 0 ? std::clamp(g.rho0 + (h - g.t0) / g.slope, g.rho0, g.rho1) : g.rho0;
    // Lower half circle t = tc − √(r² − (ρ − rc)²), increasing on [rc, rc + r].
    const double q = g.tc - h;
    return std::clamp(g.rc + std::sqrt(std::max(0.0, g.r * g.r - q * q)), g.rho0, g.rho1);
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
  auto f = [](double v) { return gbuf::FormatFixed(v, 6); };
  std::string out;
  switch (kind) {
    case CutterKind::kFlat: out = "flat:" + f(diameterMm); break;
    case CutterKind::kBall: out = "ball:" + f(diameterMm); break;
    case CutterKind::kBull: out = "bull:" + f(diameterMm) + ":" + f(cornerRadiusMm); break;
    case CutterKind::kVee:
      out = "vee:" + f(diameterMm) + ":" + f(angleDeg) + (tipDiameterMm > 0 ? ":" + f(tipDiameterMm) : "");
      break;
    case CutterKind::kTaperBall:
      out = "taperball:" + f(diameterMm) + ":" + f(angleDeg) + ":" + f(tipDiameterMm);
      break;
  }
  if (flutes != 2) out += ",flutes=" + std::to_string(flutes);
  if (std::isfinite(fluteLengthMm)) out += ",flute=" + f(fluteLengthMm);
  if (shankDiameterMm > 0) out += ",shank=" + f(shankDiameterMm);
  if (std::isfinite(reachMm)) out += ",reach=" + f(reachMm);
  if (holderDiameterMm > 0) out += ",holder=" + f(holderDiameterMm);
  return out;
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

namespace {

// One number of a tool spec, whole or refused with the spec in the message.
gbuf::Expected<double> SpecNumber(std::string_view spec, std::string_view what, std::string_view text,
                                  const std::string& usage) {
  double v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size())
    return Status(ErrorCode::kUnknownTool, "tool '" + std::string(spec) + "': " + std::string(what) + " '" +
                                               std::string(text) + "' is not a number" + usage);
  if (!std::isfinite(v) || v < 0 || v > 1000)
    return Status(ErrorCode::kInvalidArgument, "tool '" + std::string(spec) + "': " + std::string(what) +
                                                   " must be in [0, 1000]" + usage);
  return v;
}

Status BadTool(std::string_view spec, const std::string& why) {
  return Status(ErrorCode::kInvalidArgument, "tool '" + std::string(spec) + "': " + why);
}

}  // namespace

gbuf::Expected<Cutter> ParseToolSpec(std::string_view spec) {
  const std::string usage =
      " (expected flat:D, ball:D, bull:D:R, vee:D:ANGLE[:TIP], taperball:D:HALF_ANGLE:BALL_D, then "
      "optional ,flutes=N ,flute=L ,shank=D ,reach=L ,holder=D; mm and degrees)";
  const size_t comma = spec.find(',');
  const std::string_view head = spec.substr(0, comma);
  std::vector<std::string_view> parts;
  for (size_t p = 0;;) {
    const size_t q = head.find(':', p);
    parts.push_back(head.substr(p, q == std::string_view::npos ? std::string_view::npos : q - p));
    if (q == std::string_view::npos) break;
    p = q + 1;
  }
  if (parts.size() < 2)
    return Status(ErrorCode::kUnknownTool, "tool '" + std::string(spec) + "' has no diameter" + usage);
  const std::string_view kind = parts[0];
  const size_t want = kind == "flat" || kind == "ball" ? 2 : kind == "bull" ? 3 : kind == "taperball" ? 4 : 0;
  if (want == 0 && kind != "vee")
    return Status(ErrorCode::kUnknownTool,
                  "tool '" + std::string(spec) + "': unknown tool kind '" + std::string(kind) + "'" + usage);
  if (kind == "vee" ? parts.size() != 3 && parts.size() != 4 : parts.size() != want)
    return Status(ErrorCode::kUnknownTool,
                  "tool '" + std::string(spec) + "': wrong number of values for '" + std::string(kind) + "'" + usage);
  std::vector<double> v;
  static const char* kWhat[] = {"", "diameter", "third value", "fourth value"};
  for (size_t k = 1; k < parts.size(); ++k) {
    auto x = SpecNumber(spec, kWhat[k], parts[k], usage);
    if (!x) return x.status();
    v.push_back(*x);
  }
  const double d = v[0];
  if (d <= 0) return BadTool(spec, "diameter must be in (0, 1000] mm");
  Cutter c;
  if (kind == "flat") {
    c = MakeFlat(d);
  } else if (kind == "ball") {
    c = MakeBall(d);
  } else if (kind == "bull") {
    if (!(v[1] > 0 && v[1] < 0.5 * d)) return BadTool(spec, "corner radius must be in (0, D/2)");
    c.kind = CutterKind::kBull;
    c.diameterMm = d;
    c.cornerRadiusMm = v[1];
    c.profile = Profile::Bull(0.5 * d, v[1]);
  } else if (kind == "vee") {
    const double tip = v.size() > 2 ? v[2] : 0;
    if (!(v[1] >= 10 && v[1] <= 170)) return BadTool(spec, "included angle must be in [10, 170] degrees");
    if (!(tip < d)) return BadTool(spec, "tip diameter must be below the diameter");
    c.kind = CutterKind::kVee;
    c.diameterMm = d;
    c.angleDeg = v[1];
    c.tipDiameterMm = tip;
    c.profile = Profile::Vee(0.5 * d, v[1], 0.5 * tip);
  } else if (kind == "taperball") {
    if (!(v[1] > 0 && v[1] <= 45)) return BadTool(spec, "half angle must be in (0, 45] degrees");
    if (!(v[2] > 0 && v[2] < d)) return BadTool(spec, "ball diameter must be in (0, D)");
    c.kind = CutterKind::kTaperBall;
    c.diameterMm = d;
    c.angleDeg = v[1];
    c.tipDiameterMm = v[2];
    c.profile = Profile::TaperBall(0.5 * d, v[1], 0.5 * v[2]);
  } else {
    return Status(ErrorCode::kUnknownTool,
                  "tool '" + std::string(spec) + "': unknown tool kind '" + std::string(kind) + "'" + usage);
  }
  c.reachMm = std::numeric_limits<double>::quiet_NaN();  // auto unless reach= is given
  // key=value options after the first comma.
  std::string_view rest = comma == std::string_view::npos ? std::string_view{} : spec.substr(comma + 1);
  while (comma != std::string_view::npos) {
    const size_t next = rest.find(',');
    const std::string_view kv = rest.substr(0, next);
    const size_t eq = kv.find('=');
    if (eq == std::string_view::npos)
      return Status(ErrorCode::kUnknownTool, "tool '" + std::string(spec) + "': option '" + std::string(kv) +
                                                 "' is not key=value" + usage);
    const std::string_view key = kv.substr(0, eq);
    auto x = SpecNumber(spec, key, kv.substr(eq + 1), usage);
    if (!x) return x.status();
    if (key == "flutes") {
      if (*x < 1 || *x > 64 || *x != std::floor(*x)) return BadTool(spec, "flutes must be a whole number in [1, 64]");
      c.flutes = static_cast<int>(*x);
    } else if (key == "flute") {
      if (!(*x > 0)) return BadTool(spec, "flute length must be positive");
      c.fluteLengthMm = *x;
    } else if (key == "shank") {
      if (!(*x > 0)) return BadTool(spec, "shank diameter must be positive");
      c.shankDiameterMm = *x;
    } else if (key == "reach") {
      if (!(*x > 0)) return BadTool(spec, "reach must be positive");
      c.reachMm = *x;
    } else if (key == "holder") {
      if (!(*x > 0)) return BadTool(spec, "holder diameter must be positive");
      c.holderDiameterMm = *x;
    } else {
      return Status(ErrorCode::kUnknownTool,
                    "tool '" + std::string(spec) + "': unknown option '" + std::string(key) + "'" + usage);
    }
    if (next == std::string_view::npos) break;
    rest = rest.substr(next + 1);
  }
  // Defaults: every tool has flutes of a length and a holder (a real tool is never infinitely
  // long), so shank and holder are always checked. The reach, when not given, is long enough for
  // the stock it cuts (WithReach: the job's stock height plus the clearance).
  if (!std::isfinite(c.fluteLengthMm))
    c.fluteLengthMm = std::isfinite(c.reachMm) ? std::min(c.reachMm, DefaultFluteLengthMm(c.diameterMm))
                                               : DefaultFluteLengthMm(c.diameterMm);
  if (!(c.holderDiameterMm > 0)) c.holderDiameterMm = DefaultHolderDiameterMm(c.diameterMm);
  if (std::isfinite(c.reachMm) && c.reachMm < c.fluteLengthMm)
    return BadTool(spec, "reach (tip to holder) is shorter than the flute length");
  return c;
}

double DefaultFluteLengthMm(double diameterMm) { return 3 * diameterMm; }
double DefaultHolderDiameterMm(double diameterMm) { return std::max(32.0, 3 * diameterMm); }

Cutter WithReach(Cutter c, double stockHeightMm, double clearanceMm) {
  if (!std::isnan(c.reachMm)) return c;
  c.reachMm = std::max(c.fluteLengthMm, stockHeightMm + clearanceMm);
  return c;
}

}  // namespace cam
