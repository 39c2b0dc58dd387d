/**
 * @file motion_model.h
 * @brief GMapping's sampled odometry motion model (srr, srt, str, stt).
 */
#ifndef MRSLAM_CORE_MOTION_MODEL_H
#define MRSLAM_CORE_MOTION_MODEL_H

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
    const Pose2 d = odom_new.ominus(odom_old);
    const Pose2 s = sigmas(d);
    Pose2 noisy(d.x + rng.gaussian(s.x), d.y + rng.gaussian(s.y), normalizeAngle(d.theta + rng.gaussian(s.theta)));
    return p.oplus(noisy);
  }

 private:
  double srr_, srt_, str_, stt_;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_MOTION_MODEL_H
