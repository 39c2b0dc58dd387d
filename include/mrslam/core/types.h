/**
 * @file types.h
 * @brief Basic 2D geometry types of the mrslam RBPF core (ROS-free, Eigen only).
 */
#ifndef MRSLAM_CORE_TYPES_H
#define MRSLAM_CORE_TYPES_H

#include <cmath>

namespace mrslam {

/** @brief Wraps an angle to (-pi, pi]. @param a angle [rad] */
inline double normalizeAngle(double a) {
  if (a > -M_PI && a <= M_PI) return a;
  a = std::fmod(a, 2.0 * M_PI);
  if (a <= -M_PI) a += 2.0 * M_PI;
  if (a > M_PI) a -= 2.0 * M_PI;
  return a;
}

/** @brief A planar pose: position [m] and heading [rad]. */
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double theta = 0.0;

  Pose2() = default;
  Pose2(double x_, double y_, double theta_) : x(x_), y(y_), theta(theta_) {}

  /** @brief Composition this ⊕ d (d expressed in this pose's frame). */
  Pose2 oplus(const Pose2& d) const {
    const double c = std::cos(theta), s = std::sin(theta);
    return Pose2(x + c * d.x - s * d.y, y + s * d.x + c * d.y, normalizeAngle(theta + d.theta));
  }

  /** @brief Relative pose of this seen from @p from: from^-1 ⊕ this. */
  Pose2 ominus(const Pose2& from) const {
    const double c = std::cos(from.theta), s = std::sin(from.theta);
    const double dx = x - from.x, dy = y - from.y;
    return Pose2(c * dx + s * dy, -s * dx + c * dy, normalizeAngle(theta - from.theta));
  }

  bool isFinite() const { return std::isfinite(x) && std::isfinite(y) && std::isfinite(theta); }
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_TYPES_H
