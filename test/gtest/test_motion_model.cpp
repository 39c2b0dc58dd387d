#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "mrslam/core/motion_model.h"

using mrslam::MotionModel;
using mrslam::Pose2;
using mrslam::Rng;

namespace {
struct Stats {
  double mx = 0, my = 0, mt = 0, sx = 0, sy = 0, st = 0;
};
Stats sample(const MotionModel& mm, const Pose2& start, const Pose2& o_old, const Pose2& o_new, int n) {
  std::vector<Pose2> d;
  Rng rng(42);
  for (int i = 0; i < n; ++i) d.push_back(mm.draw(start, o_new, o_old, rng).ominus(start));
  Stats s;
  for (const auto& p : d) {
    s.mx += p.x;
    s.my += p.y;
    s.mt += p.theta;
  }
  s.mx /= n;
  s.my /= n;
  s.mt /= n;
  for (const auto& p : d) {
    s.sx += (p.x - s.mx) * (p.x - s.mx);
    s.sy += (p.y - s.my) * (p.y - s.my);
    s.st += (p.theta - s.mt) * (p.theta - s.mt);
  }
  s.sx = std::sqrt(s.sx / (n - 1));
  s.sy = std::sqrt(s.sy / (n - 1));
  s.st = std::sqrt(s.st / (n - 1));
  return s;
}
}  // namespace

TEST(MotionModel, SampleStatisticsMatchTheModel) {
  const MotionModel mm(0.1, 0.2, 0.1, 0.2);
  const Pose2 o_old(3.0, -1.0, 0.7), start(-2.0, 5.0, -2.5);
  const Pose2 inc(0.4, 0.05, 0.15);
  const Pose2 o_new = o_old.oplus(inc);
  const int n = 40000;
  const Stats s = sample(mm, start, o_old, o_new, n);
  const Pose2 sig = mm.sigmas(inc);
  EXPECT_NEAR(sig.x, 0.1 * 0.4 + 0.1 * 0.15 + 0.03 * 0.05, 1e-12);
  EXPECT_NEAR(sig.theta, 0.2 * 0.15 + 0.2 * std::hypot(0.4, 0.05), 1e-12);
  // Increment is expressed in the particle frame, so its mean is the odometry increment.
  EXPECT_NEAR(s.mx, inc.x, 4 * sig.x / std::sqrt(n) + 1e-3);
  EXPECT_NEAR(s.my, inc.y, 4 * sig.y / std::sqrt(n) + 1e-3);
  EXPECT_NEAR(s.mt, inc.theta, 4 * sig.theta / std::sqrt(n));
  EXPECT_NEAR(s.st, sig.theta, 0.03 * sig.theta);
  EXPECT_NEAR(s.sx, sig.x, 0.03 * sig.x);
  EXPECT_NEAR(s.sy, sig.y, 0.03 * sig.y);
}

TEST(MotionModel, PropagatedCovarianceMatchesChainedDraws) {
  // 15 odometry steps along a curve, drawn one after the other as the filter does between two
  // updates: propagate()'s mean and covariance against 40000 chained draws.
  const MotionModel mm(0.1, 0.2, 0.1, 0.2);
  std::vector<Pose2> odo{Pose2(1, 2, 0.3)};
  for (int i = 0; i < 15; ++i) odo.push_back(odo.back().oplus(Pose2(0.07, 0.005, 0.03)));
  Pose2 rel;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 1; i < odo.size(); ++i) mm.propagate(odo[i].ominus(odo[i - 1]), &rel, &cov);
  const Pose2 composed = odo.back().ominus(odo.front());
  EXPECT_NEAR(rel.x, composed.x, 1e-12);
  EXPECT_NEAR(rel.y, composed.y, 1e-12);
  EXPECT_NEAR(rel.theta, composed.theta, 1e-12);
  const int n = 40000;
  const Pose2 start(-3, 4, 2.0);
  Rng rng(7);
  std::vector<Eigen::Vector3d> d;
  Eigen::Vector3d mu = Eigen::Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    Pose2 p = start;
    for (size_t i = 1; i < odo.size(); ++i) p = mm.draw(p, odo[i], odo[i - 1], rng);
    const Pose2 r = p.ominus(start);
    d.emplace_back(r.x, r.y, r.theta);
    mu += d.back();
  }
  mu /= n;
  Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
  for (const auto& e : d) c += (e - mu) * (e - mu).transpose();
  c /= n - 1;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(mu(i), Eigen::Vector3d(rel.x, rel.y, rel.theta)(i), 4 * std::sqrt(cov(i, i) / n) + 2e-3);
    for (int j = 0; j < 3; ++j)  // sampling error of a covariance entry ~ sqrt(c_ii c_jj / n); 5 % allows 10 sigma
      EXPECT_NEAR(c(i, j), cov(i, j), 0.05 * std::sqrt(cov(i, i) * cov(j, j))) << i << "," << j;
  }
  // The heading noise carries into position: the lateral variance exceeds the sum of the
  // per-step lateral variances alone.
  double lateral_only = 0;
  for (size_t i = 1; i < odo.size(); ++i) {
    const Pose2 s = mm.sigmas(odo[i].ominus(odo[i - 1]));
    lateral_only += s.y * s.y;
  }
  EXPECT_GT(cov(1, 1), 2 * lateral_only);
}

TEST(MotionModel, NoMotionNoNoise) {
  const MotionModel mm(0.1, 0.2, 0.1, 0.2);
  Rng rng(1);
  const Pose2 o(1, 2, 3), p(-1, 0.5, 0.1);
  const Pose2 q = mm.draw(p, o, o, rng);
  EXPECT_DOUBLE_EQ(q.x, p.x);
  EXPECT_DOUBLE_EQ(q.y, p.y);
  EXPECT_NEAR(q.theta, p.theta, 1e-15);
}

TEST(MotionModel, PureRotationNoiseGrowsWithStr) {
  const MotionModel mm(0.1, 0.2, 0.1, 0.2);
  const Pose2 s = mm.sigmas(Pose2(0, 0, 0.5));
  EXPECT_NEAR(s.x, 0.05, 1e-12);
  EXPECT_NEAR(s.y, 0.05, 1e-12);
  EXPECT_NEAR(s.theta, 0.1, 1e-12);
}

TEST(MotionModel, SameSeedSameDraw) {
  const MotionModel mm(0.1, 0.2, 0.1, 0.2);
  Rng a(7, 3, 2), b(7, 3, 2), c(7, 3, 3);
  const Pose2 o0(0, 0, 0), o1(1, 0.1, 0.2);
  const Pose2 pa = mm.draw(Pose2(), o1, o0, a), pb = mm.draw(Pose2(), o1, o0, b), pc = mm.draw(Pose2(), o1, o0, c);
  EXPECT_EQ(pa.x, pb.x);
  EXPECT_EQ(pa.theta, pb.theta);
  EXPECT_NE(pa.x, pc.x);
}

TEST(Pose2, ComposeAndInvert) {
  const Pose2 a(1, 2, 0.5), d(0.3, -0.2, 1.0);
  const Pose2 b = a.oplus(d);
  const Pose2 back = b.ominus(a);
  EXPECT_NEAR(back.x, d.x, 1e-12);
  EXPECT_NEAR(back.y, d.y, 1e-12);
  EXPECT_NEAR(back.theta, d.theta, 1e-12);
  EXPECT_NEAR(mrslam::normalizeAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(mrslam::normalizeAngle(-3 * M_PI / 2), M_PI / 2, 1e-12);
}
