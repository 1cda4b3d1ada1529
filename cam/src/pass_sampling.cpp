#include "cam/pass_sampling.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cam {

namespace {

struct Sample {
  double s, z;
};

// Refines the interval (p, q) of a pass and appends what follows p (q included) to `out`.
// Accepts the chord when the tool moved along it cuts the part model by at most chordTol
// (checked exactly by the sampler); otherwise splits it at the CL midpoint, down to minPitch,
// where the CL steps: there the pass goes level, raised until that level move is safe too, with
// verticals at the lower end(s).
void Refine(const ClSampler& cl, const Eigen::Vector2d& a, const Eigen::Vector2d& dir,
            const Sample& p, const Sample& q, const PassSampling& opt, PassStats& st,
            std::vector<Sample>& out) {
  auto at = [&](const Sample& x) {
    const Eigen::Vector2d xy = a + x.s * dir;
    return Eigen::Vector3d(xy.x(), xy.y(), x.z);
  };
  ++st.chordChecks;
  if (cl.ChordWithin(at(p), at(q), opt.chordTolMm)) {
    out.push_back(q);
    return;
  }
  if (q.s - p.s > opt.minPitchMm) {
    ++st.refinements;
    const double ms = 0.5 * (p.s + q.s);
    const Eigen::Vector2d m = a + ms * dir;
    const Sample mid{ms, cl.At(m.x(), m.y())};
    ++st.evaluations;
    Refine(cl, a, dir, p, mid, opt, st, out);
    Refine(cl, a, dir, mid, q, opt, st, out);
    return;
  }
  ++st.steps;
  double top = std::max(p.z, q.z);
  ++st.chordChecks;
  top += cl.ChordGouge(at({p.s, top}), at({q.s, top}));
  if (top > p.z) out.push_back({p.s, top});
  if (top > q.z) out.push_back({q.s, top});
  out.push_back(q);
}

}  // namespace

std::vector<size_t> SimplifyOneSided(const std::vector<double>& s, const std::vector<double>& z,
                                     double tol) {
  const size_t n = s.size();
  std::vector<size_t> keep;
  if (n == 0) return keep;
  // Rounding slack of the "on or above" test: chords are evaluated in double from values of a
  // few hundred mm, so 1e-9 mm is ~1e4 ulps — far below any machining tolerance.
  constexpr double kSlack = 1e-9;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  size_t anchor = 0;
  double lo = -kInf, hi = kInf;  // slopes of chords from the anchor that respect the points passed
  keep.push_back(0);
  auto restart = [&](size_t at) {
    keep.push_back(at);
    anchor = at;
    lo = -kInf;
    hi = kInf;
  };
  for (size_t k = 1; k < n;) {
    if (s[k] == s[k - 1] && anchor != k - 1) {
      restart(k - 1);  // the foot of a vertical is kept
      continue;
    }
    const double ds = s[k] - s[anchor];
    if (ds <= 0) {  // vertical from the anchor: keep its top too
      restart(k);
      ++k;
      continue;
    }
    const double slope = (z[k] - z[anchor]) / ds;
    if (slope < lo - kSlack / ds || slope > hi + kSlack / ds) {
      restart(k - 1);  // the chord to k − 1 was feasible; k is tried again from there
      continue;
    }
    lo = std::max(lo, slope);                        // later chords pass on or above z[k]
    hi = std::min(hi, (z[k] + tol - z[anchor]) / ds);  // and at most tol above it
    ++k;
  }
  if (keep.back() != n - 1) keep.push_back(n - 1);
  return keep;
}

int PassIntervals(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double pitchMm) {
  return std::max(1, static_cast<int>(std::ceil((b - a).norm() / pitchMm - 1e-9)));
}

std::vector<Eigen::Vector3d> SamplePass(const ClSampler& cl, const Eigen::Vector2d& a,
                                        const Eigen::Vector2d& b, const PassSampling& opt,
                                        PassStats* stats, const std::vector<double>* uniform) {
  PassStats st;
  const double len = (b - a).norm();
  const Eigen::Vector2d dir = len > 0 ? Eigen::Vector2d((b - a) / len) : Eigen::Vector2d(1, 0);
  const int n = PassIntervals(a, b, opt.pitchMm);
  if (uniform && uniform->size() != static_cast<size_t>(n) + 1) uniform = nullptr;
  // The uniform samples: from the caller's CL map where it has them, else from the model.
  auto sampleAt = [&](int k, const Eigen::Vector2d& p) {
    if (uniform) return (*uniform)[static_cast<size_t>(k)];
    ++st.evaluations;
    return cl.At(p.x(), p.y());
  };
  std::vector<Sample> raw;
  raw.reserve(static_cast<size_t>(n) + 1);
  Sample prev{0, sampleAt(0, a)};
  raw.push_back(prev);
  for (int k = 1; k <= n; ++k) {
    const double s = k == n ? len : len * k / n;
    const Eigen::Vector2d p = a + s * dir;
    const Sample cur{s, sampleAt(k, p)};
    if (len > 0) Refine(cl, a, dir, prev, cur, opt, st, raw);
    prev = cur;
  }
  std::vector<double> ss(raw.size()), zz(raw.size());
  for (size_t k = 0; k < raw.size(); ++k) {
    ss[k] = raw[k].s;
    zz[k] = raw[k].z;
  }
  const std::vector<size_t> keep = SimplifyOneSided(ss, zz, opt.simplifyTolMm);
  std::vector<Eigen::Vector3d> out;
  out.reserve(keep.size());
  for (size_t k : keep) {
    const Eigen::Vector2d p = k + 1 == raw.size() ? b : Eigen::Vector2d(a + raw[k].s * dir);
    out.emplace_back(p.x(), p.y(), raw[k].z);
  }
  st.pointsBefore = static_cast<int64_t>(raw.size());
  st.pointsAfter = static_cast<int64_t>(out.size());
  if (stats) stats->Add(st);
  return out;
}

}  // namespace cam
