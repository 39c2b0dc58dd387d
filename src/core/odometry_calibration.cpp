#include "mrslam/core/odometry_calibration.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace mrslam {

OdometryCalibration::OdometryCalibration(double prior, double max_residual_xy, double max_residual_theta,
                                         double max_coefficient)
    : prior_(prior), max_xy_(max_residual_xy), max_theta_(max_residual_theta), max_coef_(max_coefficient) {}

bool OdometryCalibration::add(const Pose2& odom, const Pose2& corrected) {
  if (!odom.isFinite() || !corrected.isFinite()) return false;
  const Eigen::Vector3d d(odom.x, odom.y, odom.theta);
  const Eigen::Vector3d r(corrected.x - odom.x, corrected.y - odom.y, normalizeAngle(corrected.theta - odom.theta));
  if (std::hypot(r.x(), r.y()) > max_xy_ || std::fabs(r.z()) > max_theta_) return false;
  xtx_ += d * d.transpose();
  xty_ += d * r.transpose();
  ++used_;
  const Eigen::Matrix3d a = xtx_ + prior_ * Eigen::Matrix3d::Identity();
  // Ridge solution: A W^T = X^T R, so W = (A^-1 X^T R)^T.
  w_ = a.ldlt().solve(xty_).transpose();
  w_ = w_.cwiseMax(-max_coef_).cwiseMin(max_coef_);
  return true;
}

Pose2 OdometryCalibration::apply(const Pose2& d) const {
  const Eigen::Vector3d v(d.x, d.y, d.theta);
  const Eigen::Vector3d c = v + w_ * v;
  return Pose2(c.x(), c.y(), normalizeAngle(c.z()));
}

}  // namespace mrslam
