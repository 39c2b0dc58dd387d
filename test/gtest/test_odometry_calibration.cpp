// OdometryCalibration: the odometry's systematic error learnt from corrected stretches.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "mrslam/core/odometry_calibration.h"
#include "mrslam/core/rng.h"

using namespace mrslam;

namespace {
// A differential-drive robot whose odometry over-reads travel by 3 %, under-reads turns by 2 %
// and adds 0.05 rad of turn per metre (unequal wheels). True = odometry + W odometry with:
Eigen::Matrix3d trueW() {
  Eigen::Matrix3d w = Eigen::Matrix3d::Zero();
  w(0, 0) = 1.0 / 1.03 - 1.0;
  w(2, 0) = -0.05;
  w(2, 2) = 1.0 / 0.98 - 1.0;
  return w;
}
Pose2 truthOf(const Pose2& d) {
  const Eigen::Vector3d v(d.x, d.y, d.theta);
  const Eigen::Vector3d t = v + trueW() * v;
  return Pose2(t.x(), t.y(), t.z());
}
// Stretches of one update each: straight runs, arcs and turns on the spot, forwards and back,
// with the scan matcher's noise (1 cm, 0.3 deg) on the corrected increment.
void feed(OdometryCalibration* cal, int n, uint64_t seed) {
  Rng rng(seed);
  for (int k = 0; k < n; ++k) {
    const double dx = (k % 7 == 6 ? -0.3 : 1.0) * (0.2 + 0.8 * rng.uniform());
    const double dth = (k % 3 == 0) ? 0.0 : (rng.uniform() - 0.5) * 1.0;
    const Pose2 odom(dx, 0.02 * (rng.uniform() - 0.5), dth);
    const Pose2 t = truthOf(odom);
    ASSERT_TRUE(cal->add(odom, Pose2(t.x + rng.gaussian(0.01), t.y + rng.gaussian(0.01), t.theta + rng.gaussian(0.005))));
  }
}
}  // namespace

TEST(OdometryCalibration, IsTheIdentityUntilItHasLearnt) {
  const OdometryCalibration cal;
  const Pose2 d(0.7, -0.1, 0.3);
  const Pose2 c = cal.apply(d);
  EXPECT_EQ(c.x, d.x);
  EXPECT_EQ(c.y, d.y);
  EXPECT_EQ(c.theta, d.theta);
  EXPECT_EQ(cal.used(), 0);
}

TEST(OdometryCalibration, LearnsTravelScaleTurnScaleAndTurnPerMetre) {
  OdometryCalibration cal;
  feed(&cal, 400, 1);
  EXPECT_EQ(cal.used(), 400);
  const Eigen::Matrix3d w = cal.coefficients();
  EXPECT_NEAR(w(0, 0), trueW()(0, 0), 0.005);
  EXPECT_NEAR(w(2, 0), trueW()(2, 0), 0.005);
  EXPECT_NEAR(w(2, 2), trueW()(2, 2), 0.005);
  // A metre and a quarter turn: the raw odometry is 2.9 cm and 1.0 degree off; the calibrated
  // one within a fifth of that (the prior still holds the turn scale back: turns on the spot
  // add little to the sums of squares).
  const Pose2 d(1.0, 0.0, M_PI / 2), t = truthOf(d), c = cal.apply(d);
  EXPECT_LT(std::hypot(c.x - t.x, c.y - t.y), 0.2 * std::hypot(d.x - t.x, d.y - t.y));
  EXPECT_LT(std::fabs(c.theta - t.theta), 0.25 * std::fabs(d.theta - t.theta));
  EXPECT_GT(std::fabs(d.theta - t.theta), 0.015);
}

TEST(OdometryCalibration, ThePriorHoldsFewStretchesBack) {
  // Two stretches cannot say much: the model moves towards the truth, but by less than it.
  OdometryCalibration cal;
  feed(&cal, 2, 3);
  const double learnt = cal.coefficients()(2, 0);
  EXPECT_LT(learnt, 0.0);
  EXPECT_GT(learnt, trueW()(2, 0));
  OdometryCalibration weak(0.01);
  feed(&weak, 2, 3);
  EXPECT_LT(weak.coefficients()(2, 0), learnt);  // a weaker prior follows the data further
}

TEST(OdometryCalibration, IgnoresJumpsAndNonFiniteStretches) {
  OdometryCalibration cal;
  feed(&cal, 200, 5);
  const Eigen::Matrix3d before = cal.coefficients();
  // A relocalisation (1 m off) and a wide-search turn (0.5 rad) are not odometry error.
  EXPECT_FALSE(cal.add(Pose2(1.0, 0.0, 0.0), Pose2(2.0, 0.0, 0.0)));
  EXPECT_FALSE(cal.add(Pose2(1.0, 0.0, 0.0), Pose2(1.0, 0.0, 0.5)));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(cal.add(Pose2(nan, 0.0, 0.0), Pose2(1.0, 0.0, 0.0)));
  EXPECT_FALSE(cal.add(Pose2(1.0, 0.0, 0.0), Pose2(1.0, std::numeric_limits<double>::infinity(), 0.0)));
  EXPECT_EQ(cal.used(), 200);
  EXPECT_EQ((cal.coefficients() - before).norm(), 0.0);
}

TEST(OdometryCalibration, CoefficientsStayBounded) {
  // Corrupt odometry that reads a tenth of the travel: the model saturates instead of exploding.
  OdometryCalibration cal(5.0, 10.0, 10.0, 0.5);
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(cal.add(Pose2(0.1, 0.0, 0.0), Pose2(1.0, 0.0, 0.0)));
  EXPECT_DOUBLE_EQ(cal.coefficients()(0, 0), 0.5);
  EXPECT_TRUE(std::isfinite(cal.apply(Pose2(1.0, 1.0, 1.0)).x));
}
