/**
 * @file motion_model.h
 * @brief GMapping's sampled odometry motion model (srr, srt, str, stt).
 */
#ifndef MRSLAM_CORE_MOTION_MODEL_H
#define MRSLAM_CORE_MOTION_MODEL_H

#include <Eigen/Core>

#include "mrslam/core/rng.h"
#include "mrslam/core/types.h"

namespace mrslam {

/**
 * @brief Odometry motion model with GMapping's four noise terms.
 *
 * The odometry increment d = odom_new ⊖ odom_old (in the old robot frame) is perturbed with
 * independent Gaussians of standard deviation
 *   sx = srr |dx| + str |dtheta| + 0.3 srr |dy|,
 *   sy = srr |dy| + str |dtheta| + 0.3 srr |dx|,
 *   st = stt |dtheta| + srt sqrt(dx^2 + dy^2),
 * exactly as GMapping's MotionModel::drawFromMotion, and composed onto the particle pose.
 */
class MotionModel {
 public:
  MotionModel(double srr, double srt, double str, double stt) : srr_(srr), srt_(srt), str_(str), stt_(stt) {}

  /** @brief Standard deviations (x, y, theta) of the perturbation for the increment @p d. */
  Pose2 sigmas(const Pose2& d) const {
    const double sxy = 0.3 * srr_;
    const double adx = std::fabs(d.x), ady = std::fabs(d.y), adt = std::fabs(d.theta);
    return Pose2(srr_ * adx + str_ * adt + sxy * ady, srr_ * ady + str_ * adt + sxy * adx,
                 stt_ * adt + srt_ * std::sqrt(d.x * d.x + d.y * d.y));
  }

  /**
   * @brief Draws a new pose for a particle.
   * @param p particle pose before the motion
   * @param odom_new odometry pose now, @param odom_old odometry pose at the previous scan
   * @param rng random source of this particle and step
   */
  Pose2 draw(const Pose2& p, const Pose2& odom_new, const Pose2& odom_old, Rng& rng) const {
    return drawStep(p, odom_new.ominus(odom_old), rng);
  }

  /** @brief draw() for the odometry increment @p d (odom_new ⊖ odom_old) itself. */
  Pose2 drawStep(const Pose2& p, const Pose2& d, Rng& rng) const {
    const Pose2 s = sigmas(d);
    Pose2 noisy(d.x + rng.gaussian(s.x), d.y + rng.gaussian(s.y), normalizeAngle(d.theta + rng.gaussian(s.theta)));
    return p.oplus(noisy);
  }

  /**
   * @brief First-order propagation of draw()'s noise over one more odometry increment.
   *
   * Tracks the distribution of a particle's pose relative to a reference pose (its pose at the
   * last filter update) while draw() is applied scan after scan: the mean is the composed
   * odometry, the covariance grows by the step's noise (added in the frame of the pose before
   * the step, as draw() does) and carries the earlier heading uncertainty into position.
   * This is the odometry prior p(x_t | x_{t-1}, u) of the improved proposal (Grisetti et al.
   * 2007, eq. 3.1-3.3) for the scans accumulated since the reference.
   * @param d odometry increment of the step (odom_new ominus odom_old)
   * @param[in,out] rel mean relative pose, composed with @p d
   * @param[in,out] cov covariance of (x, y, theta) of @p rel, in the reference frame
   */
  void propagate(const Pose2& d, Pose2* rel, Eigen::Matrix3d* cov) const {
    const Pose2 s = sigmas(d);
    const double c = std::cos(rel->theta), sn = std::sin(rel->theta);
    Eigen::Matrix3d J = Eigen::Matrix3d::Identity();  // d(rel oplus d) / d rel
    J(0, 2) = -sn * d.x - c * d.y;
    J(1, 2) = c * d.x - sn * d.y;
    Eigen::Matrix3d G = Eigen::Matrix3d::Identity();  // d(rel oplus (d + noise)) / d noise
    G(0, 0) = c;
    G(0, 1) = -sn;
    G(1, 0) = sn;
    G(1, 1) = c;
    const Eigen::Vector3d q(s.x * s.x, s.y * s.y, s.theta * s.theta);
    *cov = J * (*cov) * J.transpose() + G * q.asDiagonal() * G.transpose();
    *rel = rel->oplus(d);
  }

 private:
  double srr_, srt_, str_, stt_;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_MOTION_MODEL_H
