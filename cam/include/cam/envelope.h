// The one primitive behind exact drop-cutter and exact sweep: the tool against a line segment.
//
// For a tool of profile t and a pixel centre p, and a segment a→b:
//   SegmentLowerEnvelope = min over s ∈ [0, 1] with ρ(s) ≤ R of  z(s) + t(ρ(s)),
//   z(s) = a.z + s (b.z − a.z),  ρ(s) = |a_xy + s (b_xy − a_xy) − p|.
// * Sweep: a, b are tip positions of a move; the value is the lowest point of the swept tool
//   above p (the machined height there).
// * Drop-cutter on a part edge: with a, b the edge's end points and z negated, minus the value is
//   the highest tip position at p where the tool touches the edge (vertices included, as the
//   segment's end points).
// z(s) + t(ρ(s)) is convex in s (t is convex and non-decreasing, ρ(s) is convex), so the minimum
// is unique. Closed forms: flat (an end of the reachable interval) and axis-centred arcs (ball and
// offset ball: tangency in the vertical plane of the segment). Other profiles: golden-section
// search to 1e-10 of the segment, which bounds the value error by 1e-10·|ab|·(|slope| + t'),
// far below the 1e-4 mm the oracle is held to.
#pragma once

#include <Eigen/Core>

#include "cam/cutter.h"

namespace cam {

struct EnvelopeHit {
  double value;  // +∞ when the segment never comes within the tool radius of p
  double s;      // parameter of the minimum, in [0, 1]
};

EnvelopeHit SegmentLowerEnvelope(const Profile& prof, double px, double py,
                                 const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// The generic (golden-section) path, exposed so tests can hold the closed forms against it.
EnvelopeHit SegmentLowerEnvelopeGeneric(const Profile& prof, double px, double py,
                                        const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace cam
