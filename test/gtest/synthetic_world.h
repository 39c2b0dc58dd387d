// Synthetic rooms and ray-cast scans for the core gtests.
#ifndef MRSLAM_TEST_SYNTHETIC_WORLD_H
#define MRSLAM_TEST_SYNTHETIC_WORLD_H

#include <cmath>
#include <limits>
#include <vector>

#include "mrslam/core/scan_matcher.h"
#include "mrslam/core/types.h"

namespace mrslam_test {

struct Segment {
  double x0, y0, x1, y1;
};

/** A 10 m x 8 m room with an off-centre box and a diagonal wall piece (no symmetry). */
inline std::vector<Segment> room() {
  std::vector<Segment> w = {{-5, -4, 5, -4}, {5, -4, 5, 4}, {5, 4, -5, 4}, {-5, 4, -5, -4},
                            {1, 1, 2, 1},    {2, 1, 2, 2.5}, {2, 2.5, 1, 2.5}, {1, 2.5, 1, 1},
                            {-4, -2, -2.5, -3.5}, {-3, 2, -1.5, 3}};
  return w;
}

/** Range along a ray, +inf if nothing is hit. */
inline double castRay(const std::vector<Segment>& world, double ox, double oy, double a) {
  const double dx = std::cos(a), dy = std::sin(a);
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : world) {
    const double ex = s.x1 - s.x0, ey = s.y1 - s.y0;
    const double den = dx * ey - dy * ex;
    if (std::fabs(den) < 1e-12) continue;
    const double qx = s.x0 - ox, qy = s.y0 - oy;
    const double t = (qx * ey - qy * ex) / den;
    const double u = (qx * dy - qy * dx) / den;
    if (t > 1e-9 && u >= 0.0 && u <= 1.0 && t < best) best = t;
  }
  return best;
}

/** A 361-beam, 180 degree scan from robot pose @p p (laser at the robot origin). */
inline mrslam::LaserScan scanAt(const std::vector<Segment>& world, const mrslam::Pose2& p, double stamp,
                                int beams = 361, double fov = M_PI) {
  mrslam::LaserScan s;
  s.stamp = stamp;
  s.angle_min = -fov / 2;
  s.angle_increment = fov / (beams - 1);
  s.range_min = 0.02;
  s.range_max = 30.0;
  for (int i = 0; i < beams; ++i) {
    const double r = castRay(world, p.x, p.y, p.theta + s.angle_min + i * s.angle_increment);
    s.ranges.push_back(static_cast<float>(r > s.range_max ? std::numeric_limits<double>::infinity() : r));
  }
  return s;
}

}  // namespace mrslam_test

#endif  // MRSLAM_TEST_SYNTHETIC_WORLD_H
