// Inverse offset: cutter-location (CL) heights from a G-buffer, as a grey-scale dilation of the
// depth plane by the cutter profile:
//   CL(p) = max( floor, max over pixels q with |q − p| ≤ R of depth(q) − t(|q − p|) ).
// This is the brute-force form: every pixel of the footprint, O(R²/h²) per CL sample. It is the
// baseline the fast inverse offset is measured against.
//
// Accuracy (point sampling): each depth pixel is a true surface point, so CL ≤ exact drop-cutter
// (up to rounding) — the error is always toward a gouge, and shrinks with the depth pitch.
//
// Threads: rows of the output run in parallel (oneTBB).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <limits>
#include <vector>

#include "cam/cutter.h"
#include "gbuf/gbuffer.h"

namespace cam {

// Where CL heights come from, for path generators that sample at arbitrary points.
class ClSampler {
 public:
  virtual ~ClSampler() = default;
  virtual double At(double x, double y) const = 0;  // tip height, never below the floor
  // How deep the tool, moved straight from tip position a to b, cuts into the part model
  // (≥ 0; 0 = the move is safe). Exact against the sampler's model.
  virtual double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const = 0;
  // Whether that move cuts at most `tolMm` into the part model: the decision a path needs, which
  // may stop as soon as it is known (exact models bound each triangle's cut and stop there).
  virtual bool ChordWithin(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tolMm) const {
    return ChordGouge(a, b) <= tolMm;
  }
};

// CL at one point from the depth plane (brute force over the footprint).
double ClBruteForceAt(const gbuf::Raster<double>& depth, const Profile& prof, double x, double y,
                      double floorZ);

// CL at the pixel centres of `out` from `depth`; both grids must have the same pitch and
// pixel-aligned origins (the kernel of offsets is computed once). Returns kInvalidArgument if not.
gbuf::Expected<gbuf::Raster<double>> InverseOffsetBruteForce(const gbuf::Raster<double>& depth,
                                                             const Profile& prof,
                                                             const gbuf::Grid& out, double floorZ);

// CL at every pixel centre of any grid from any depth plane (per-point footprint).
gbuf::Raster<double> InverseOffsetBruteForceAnyGrid(const gbuf::Raster<double>& depth,
                                                    const Profile& prof, const gbuf::Grid& out,
                                                    double floorZ);

// The deepest penetration of the tool swept from a to b into the depth samples: the largest
// depth(q) − (lowest point of the swept tool above q) over the pixels in reach, or 0.
double ChordGougeOnDepth(const gbuf::Raster<double>& depth, const Profile& prof,
                         const Eigen::Vector3d& a, const Eigen::Vector3d& b);

class DepthBufferSampler final : public ClSampler {
 public:
  DepthBufferSampler(const gbuf::Raster<double>& depth, Profile prof, double floorZ)
      : depth_(depth), prof_(std::move(prof)), floor_(floorZ) {}
  double At(double x, double y) const override {
    return ClBruteForceAt(depth_, prof_, x, y, floor_);
  }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override {
    return ChordGougeOnDepth(depth_, prof_, a, b);
  }

 private:
  const gbuf::Raster<double>& depth_;
  Profile prof_;
  double floor_;
};

// A sampler for the tool lifted by `lift` mm: what carries the cutter above its flutes (a shank
// or holder ring of its own radius, sampled by `base` as a flat disc) must clear the part, so its
// tip may go no lower than base.At − lift.
class LiftedSampler final : public ClSampler {
 public:
  LiftedSampler(const ClSampler& base, double lift) : base_(base), lift_(lift) {}
  double At(double x, double y) const override { return base_.At(x, y) - lift_; }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override {
    const Eigen::Vector3d up(0, 0, lift_);
    return base_.ChordGouge(a + up, b + up);
  }
  bool ChordWithin(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tolMm) const override {
    const Eigen::Vector3d up(0, 0, lift_);
    return base_.ChordWithin(a + up, b + up, tolMm);
  }

 private:
  const ClSampler& base_;
  double lift_;
};

// The tool as several parts (cutter, shank ring, holder ring): the highest tip any part allows,
// and the deepest cut any part makes along a chord.
class MaxSampler final : public ClSampler {
 public:
  explicit MaxSampler(std::vector<const ClSampler*> parts) : parts_(std::move(parts)) {}
  double At(double x, double y) const override {
    double z = -std::numeric_limits<double>::infinity();
    for (const ClSampler* s : parts_) z = std::max(z, s->At(x, y));
    return z;
  }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override {
    double g = 0;
    for (const ClSampler* s : parts_) g = std::max(g, s->ChordGouge(a, b));
    return g;
  }
  bool ChordWithin(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tolMm) const override {
    for (const ClSampler* s : parts_)
      if (!s->ChordWithin(a, b, tolMm)) return false;
    return true;
  }

 private:
  std::vector<const ClSampler*> parts_;
};

}  // namespace cam
