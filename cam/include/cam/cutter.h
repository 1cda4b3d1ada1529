// Cutters as solids of revolution, given by their profile t(ρ): the height of the cutting
// surface above the tool tip at radius ρ from the axis (mm). The tool occupies
// { (ρ, z) : ρ ≤ R, z ≥ tip + t(ρ) } — a convex solid whose side is vertical above ρ = R.
//
// A Profile is a chain of line and circular-arc segments in the (ρ, t) half-plane: convex and
// non-decreasing in ρ, from ρ = 0 to its radius R. That covers flat, ball, bull (torus), V and
// tapered-ball tools, and their offsets by a sphere (stock to leave), which are again profiles of
// the same kind.
#pragma once

#include <cmath>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "gbuf/base/status.h"

namespace cam {

struct ProfileSegment {
  enum class Kind { kLine, kArc };
  Kind kind = Kind::kLine;
  double rho0 = 0, rho1 = 0;  // radial range covered, rho0 < rho1
  // Line: t(ρ) = t0 + slope·(ρ − rho0).
  double t0 = 0, slope = 0;
  // Arc (lower half of a circle): t(ρ) = tc − √(r² − (ρ − rc)²).
  double rc = 0, tc = 0, r = 0;

  double Height(double rho) const;
  double Slope(double rho) const;  // derivative at an interior ρ
};

class Profile {
 public:
  Profile() = default;

  static Profile Flat(double radius);
  static Profile Ball(double radius);
  // Bull nose (torus): flat bottom to radius − corner, then a quarter circle of `corner`.
  static Profile Bull(double radius, double corner);
  // Cone of included angle `angleDeg` (90 for a 90° V-bit) from a flat tip of radius `tipRadius`.
  static Profile Vee(double radius, double angleDeg, double tipRadius);
  // Ball tip of `tipRadius` tangent to a cone of half-angle `halfAngleDeg` (taper per side).
  static Profile TaperBall(double radius, double halfAngleDeg, double tipRadius);

  double radius() const { return radius_; }
  // t(ρ) for 0 ≤ ρ ≤ radius; +∞ beyond (the tool does not reach there).
  double Height(double rho) const;
  // t(0): 0 for a tool, −s for a tool offset by s.
  double TipHeight() const { return Height(0); }
  // A radius ρ* where `slope` (≥ 0) is a subgradient of t: where the tool touches a plane whose
  // steepest slope is `slope` (facet contact). Returns radius() for slopes beyond the last segment.
  double RhoAtSlope(double slope) const;
  // The largest radius where `slope` is a subgradient of t: [RhoAtSlope(g), RhoAtSlopeMax(g)] is
  // the whole contact interval (a line segment of slope g, or a kink whose slopes straddle g).
  double RhoAtSlopeMax(double slope) const;
  // Radii where t' jumps (slopes on either side differ): 0 for a pointed tip, segment joints,
  // and the rim when the last segment does not turn vertical there (flat, V, tapered ball).
  std::vector<double> Kinks() const;
  // The radius where the profile reaches height h above the tip: the cutting radius at an axial
  // depth h (radius() once h is at or above the rim). Half the effective diameter.
  double RhoAtHeight(double h) const;

  // The profile of this tool grown by a sphere of radius s ≥ 0 (Minkowski sum), with the tip
  // reference unchanged: a tool driven with it stays s away from the part (stock to leave).
  Profile Offset(double s) const;

  // This tool's profile with its axis widened into a disc of radius `delta` (the Minkowski sum
  // of its footprint with a disc): t_δ(ρ) = t(max(0, ρ − δ)). Dropped on a column standing
  // anywhere within δ of a point, it stays on or below where the original tool would touch that
  // column — the model of the certified inverse offset, where each depth cell is a column.
  Profile Dilate(double delta) const;

  const std::vector<ProfileSegment>& segments() const { return segs_; }

  // True when the profile is one arc centred on the axis (ball, or a ball offset by a sphere),
  // or one horizontal line (flat): the cases with closed-form contacts.
  bool IsAxisArc(double* rOut = nullptr, double* tcOut = nullptr) const;
  bool IsFlat() const;

 private:
  std::vector<ProfileSegment> segs_;
  double radius_ = 0;
};

enum class CutterKind { kFlat, kBall, kBull, kVee, kTaperBall };

// A cutter: its cutting profile, and what carries it. Above the flutes (tip + fluteLengthMm) the
// tool does not cut: a shank of shankDiameterMm up to the holder face (tip + reachMm), then the
// holder of holderDiameterMm. Material there is a collision. Lengths left at +∞ are not known,
// and what depends on them is not checked (reports say so); ParseToolSpec always gives a flute
// length and a holder, and a reach of NaN ("auto") that WithReach fixes for the stock at hand.
struct Cutter {
  CutterKind kind = CutterKind::kBall;
  double diameterMm = 6;
  double cornerRadiusMm = 0;  // bull
  double angleDeg = 0;        // vee: included angle; taperball: half-angle per side
  double tipDiameterMm = 0;   // vee: flat tip; taperball: ball diameter
  int flutes = 2;             // for chip load (feed per tooth)
  double fluteLengthMm = std::numeric_limits<double>::infinity();
  double shankDiameterMm = 0;  // 0: the cutting diameter
  double reachMm = std::numeric_limits<double>::infinity();  // tip to holder face; NaN: auto (WithReach)
  double holderDiameterMm = 0;  // 0: no holder given
  Profile profile;

  double radius() const { return 0.5 * diameterMm; }
  double shankRadius() const { return 0.5 * (shankDiameterMm > 0 ? shankDiameterMm : diameterMm); }
  bool HasShank() const { return std::isfinite(fluteLengthMm); }
  bool HasHolder() const { return holderDiameterMm > 0 && std::isfinite(reachMm); }
  bool ReachAuto() const { return std::isnan(reachMm); }
  std::string Spec() const;  // the form ParseToolSpec reads: "ball:6", "bull:10:1,flutes=4,flute=22"
};

// Tool specs on the command line: KIND:D[:A[:B]][,key=value...], lengths in mm, angles in degrees.
//   flat:D   ball:D   bull:D:CORNER_RADIUS   vee:D:INCLUDED_ANGLE[:TIP_DIAMETER]
//   taperball:D:HALF_ANGLE:BALL_DIAMETER
// Keys: flutes=N, flute=LENGTH, shank=DIAMETER, reach=LENGTH (tip to holder), holder=DIAMETER.
// Defaults: flute = DefaultFluteLengthMm(D) (or the reach, if shorter), shank = D,
// holder = DefaultHolderDiameterMm(D), reach = auto (NaN until WithReach).
gbuf::Expected<Cutter> ParseToolSpec(std::string_view spec);

double DefaultFluteLengthMm(double diameterMm);      // 3·D
double DefaultHolderDiameterMm(double diameterMm);   // max(32 mm, 3·D): a collet nut
// The tool with an auto reach made long enough for a stock `stockHeightMm` tall: the holder face
// `clearanceMm` above the stock's top when the tip is at its floor (never below the flutes).
// A given reach is kept.
Cutter WithReach(Cutter c, double stockHeightMm, double clearanceMm);

Cutter MakeFlat(double diameterMm);
Cutter MakeBall(double diameterMm);

}  // namespace cam
