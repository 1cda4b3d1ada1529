// ViewRays: the rays of a view, orthographic or perspective, for the renderers that cast rays
// (CSG trees: RenderCsgView in csg.h; volumes: RenderVolumeView in volume.h). The tool-axis
// render (RenderCsg, RenderVolume, the mesh rasterizer) is the case R = I, origin 0, orthographic.
//
// The view frame: x right, y up, z toward the viewer (right-handed). world = R·v + origin, with R
// a rotation (columns: right, up, back) and `origin` the view frame's origin in world mm.
//
// Pixel (i, j) of an image-plane Grid has centre (u, v) = (grid.cx(i), grid.cy(j)) and sees
//   orthographic: the view line (u, v, z), z ∈ ℝ — u, v in mm, the viewer at z = +∞;
//   perspective:  the view ray (−z·u, −z·v, z), z ≤ −nearMm — u, v the tangents of the angles off
//                 the axis, the eye at the view origin.
// A G-buffer rendered through ViewRays holds in `depth` the view z of the nearest hit (larger is
// nearer, kNoHit none: the top view's depth is world z, as the tool-axis render's), in `normal`
// the unit normal in the view frame turned toward the viewer.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>

#include "gbuf/base/status.h"

namespace gbuf {

struct ViewRays {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  bool perspective = false;
  double nearMm = 0;  // perspective: what lies nearer than this along the axis is cut away

  Eigen::Vector3d ToWorld(const Eigen::Vector3d& v) const { return R * v + origin; }
  Eigen::Vector3d ToView(const Eigen::Vector3d& w) const { return R.transpose() * (w - origin); }
  Eigen::Vector3d DirToView(const Eigen::Vector3d& w) const { return R.transpose() * w; }

  // The view point on pixel centre (u, v)'s ray at view z.
  Eigen::Vector3d ViewPoint(double u, double v, double z) const {
    return perspective ? Eigen::Vector3d(-z * u, -z * v, z) : Eigen::Vector3d(u, v, z);
  }
  // The unit vector from the surface toward the viewer at pixel centre (u, v), view frame.
  Eigen::Vector3d TowardViewer(double u, double v) const {
    return perspective ? Eigen::Vector3d(-u, -v, 1).normalized() : Eigen::Vector3d(0, 0, 1);
  }
  // The tool-axis view: R = I exactly, origin 0, orthographic.
  bool IsTopOrtho() const {
    return !perspective && R == Eigen::Matrix3d::Identity() && origin == Eigen::Vector3d::Zero();
  }

  // R orthonormal with determinant +1 (to 1e-12), finite numbers, nearMm ≥ 0 (> 0 in perspective).
  Status Validate() const {
    if (!R.allFinite() || !origin.allFinite() || !std::isfinite(nearMm))
      return {ErrorCode::kNonFinite, "view frame is not finite"};
    const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orth > 1e-12 || R.determinant() < 0)
      return {ErrorCode::kInvalidArgument,
              "view frame is not a rotation (|RᵀR − I| = " + std::to_string(orth) + ")"};
    if (nearMm < 0 || (perspective && !(nearMm > 0)))
      return {ErrorCode::kInvalidArgument, "perspective view needs a near distance > 0 mm, got " +
                                               std::to_string(nearMm)};
    return {};
  }
};

}  // namespace gbuf
