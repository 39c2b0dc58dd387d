/**
 * @file odometry_calibration.h
 * @brief Online estimate of the odometry's systematic error from the filter's own corrections.
 */
#ifndef MRSLAM_CORE_ODOMETRY_CALIBRATION_H
#define MRSLAM_CORE_ODOMETRY_CALIBRATION_H

#include <Eigen/Core>

#include "mrslam/core/types.h"

namespace mrslam {

/**
 * @brief Linear model of the odometry's systematic error, learnt while mapping.
 *
 * Wheel odometry errs systematically (unequal wheel diameters turn the robot a little per metre,
 * a wrong wheel base scales every turn, a wrong wheel diameter scales every metre: Borenstein's
 * UMBmark). After each filter update the best particle's corrected motion since the previous
 * update is compared with the odometry's over the same stretch, both in the robot frame at the
 * start of it, and the residual is fitted as a linear function of the odometry increment d:
 *
 *     corrected ≈ d + W d,     d = (dx, dy, dtheta)
 *
 * by ridge regression towards W = 0 (the odometry is right) with weight @p prior: a 3x3 least
 * squares on all updates so far, O(1) per update. W(2, 0) is the turn per metre, W(0, 0) the
 * scale of travel, W(2, 2) the scale of turns. Where the scans constrain the pose only partly
 * (a corridor), the corrected motion follows the odometry along the unconstrained direction and
 * W learns nothing there, which is right. Updates whose residual exceeds @p max_residual_xy or
 * @p max_residual_theta (a relocalisation, a wide-search jump) are not used; every coefficient is
 * bounded by @p max_coefficient so that corrupt odometry cannot make the model absurd.
 */
class OdometryCalibration {
 public:
  explicit OdometryCalibration(double prior = 5.0, double max_residual_xy = 0.3, double max_residual_theta = 0.3,
                               double max_coefficient = 0.5);

  /**
   * @brief Adds one stretch between two filter updates.
   * @param odom odometry increment (odom_new ⊖ odom_old)
   * @param corrected the filter's corrected increment over the same stretch
   * @return whether it was used (false: a non-finite value or a residual beyond the limits)
   */
  bool add(const Pose2& odom, const Pose2& corrected);

  /** @brief The calibrated increment d + W d (d itself before any stretch was added). */
  Pose2 apply(const Pose2& d) const;

  /** @brief The current W (rows: x, y, theta of the residual; columns: dx, dy, dtheta). */
  const Eigen::Matrix3d& coefficients() const { return w_; }
  /** @brief Number of stretches used so far. */
  int used() const { return used_; }

 private:
  double prior_, max_xy_, max_theta_, max_coef_;
  Eigen::Matrix3d xtx_ = Eigen::Matrix3d::Zero();  // sum of d d^T
  Eigen::Matrix3d xty_ = Eigen::Matrix3d::Zero();  // sum of d r^T (r: residual)
  Eigen::Matrix3d w_ = Eigen::Matrix3d::Zero();
  int used_ = 0;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_ODOMETRY_CALIBRATION_H
