// chooseOdometry: the log's odometry messages (with a latency) against the scans' own odometry.
#include <gtest/gtest.h>

#include <cmath>

#include "mrslam/core/odometry_source.h"
#include "mrslam/core/rng.h"

using namespace mrslam;

namespace {
// A wavy drive whose speed varies between 0.1 and 0.7 m/s (with a constant speed, stale
// odometry would give the right increments), integrated in 5 ms steps.
struct Log {
  std::vector<OdomSample> messages;  // 10 Hz, stamped `lag` seconds late
  std::vector<double> stamps;        // scans at 5 Hz
  std::vector<Pose2> truth, stale;   // per scan: the truth, the last message received before it
  std::vector<uint64_t> updates;     // every 5th scan
  std::unordered_map<uint64_t, Pose2> corrected;
  Log(double lag, double duration = 120.0) {
    Pose2 p;
    const double dt = 0.005;
    int k = 0;
    for (double s = 0.0; s <= duration + 1e-9; s += dt, ++k) {
      if (k % 20 == 0) messages.push_back({s + lag, p});  // the pose at s arrives at s + lag
      if (k % 40 == 7) {                                   // a scan, between two messages
        stamps.push_back(s);
        truth.push_back(p);
        Pose2 last = messages.front().pose;
        for (const auto& m : messages)
          if (m.stamp <= s) last = m.pose;
        stale.push_back(last);
      }
      const double v = 0.4 + 0.3 * std::sin(0.7 * s), w = 0.3 * std::sin(0.23 * s);
      p = p.oplus(Pose2(v * dt, 0.0, w * dt));
    }
    for (size_t i = 0; i < stamps.size(); i += 5) {
      updates.push_back(i);
      corrected[i] = truth[i];
    }
  }
};
}  // namespace

TEST(OdometrySource, InterpolatesBetweenSamplesAndHoldsOutside) {
  const std::vector<OdomSample> s = {{0.0, Pose2(0, 0, 3.0)}, {1.0, Pose2(1, 2, -3.0)}, {2.0, Pose2(3, 2, -2.5)}};
  const auto p = interpolateOdometry(s, {-1.0, 0.5, 1.5, 5.0}, 0.0);
  EXPECT_DOUBLE_EQ(p[0].x, 0.0);
  EXPECT_NEAR(p[1].x, 0.5, 1e-12);
  EXPECT_NEAR(p[1].y, 1.0, 1e-12);
  // 3.0 -> -3.0 is a turn of 0.28 rad through pi, not of -6 rad through 0.
  EXPECT_NEAR(std::fabs(p[1].theta), M_PI, 1e-9);
  EXPECT_NEAR(p[2].theta, -2.75, 1e-9);
  EXPECT_DOUBLE_EQ(p[3].x, 3.0);
  // A latency shifts the stamps: 0.5 - 0.25 -> a quarter of the way.
  EXPECT_NEAR(interpolateOdometry(s, {0.5}, -0.25)[0].x, 0.25, 1e-12);
  EXPECT_FALSE(interpolateOdometry({}, {0.5}, 0.0)[0].isFinite());
  // odometryAt() holds the end samples only within max_hold (the bag reader's 0.1 s).
  Pose2 q;
  EXPECT_TRUE(odometryAt(s, 2.05, 0.1, &q));
  EXPECT_DOUBLE_EQ(q.x, 3.0);
  EXPECT_FALSE(odometryAt(s, 2.2, 0.1, &q));
  EXPECT_FALSE(odometryAt(s, -0.2, 0.1, &q));
  EXPECT_FALSE(odometryAt(s, std::nan(""), 0.1, &q));
}

TEST(OdometrySource, PredictionErrorIsZeroForTheTruth) {
  const Log log(0.1, 40.0);
  EXPECT_LT(predictionError(log.truth, log.updates, log.corrected, 5.0), 1e-20);
  EXPECT_GT(predictionError(log.stale, log.updates, log.corrected, 5.0), 1e-5);
  std::unordered_map<uint64_t, OdometryCalibration> after;
  predictionError(log.truth, log.updates, log.corrected, 5.0, &after);
  EXPECT_EQ(after.size(), log.updates.size());
}

TEST(OdometrySource, FindsTheMessagesAndTheirLatencyWhenTheScansOdometryIsStale) {
  const Log log(0.1);
  const OdometryChoice c = chooseOdometry(log.stale, log.messages, log.stamps, log.updates, log.corrected, 5.0);
  ASSERT_TRUE(c.use_samples);
  EXPECT_NEAR(c.latency, 0.1, 0.021);
  EXPECT_LT(c.best_error, 0.1 * c.own_error);
  ASSERT_EQ(c.odom.size(), log.stamps.size());
  EXPECT_EQ(c.calibration.size(), log.updates.size());
  // The chosen odometry is the truth up to interpolation between 10 Hz messages.
  double worst = 0.0;
  for (size_t i = 1; i < c.odom.size(); ++i) {
    const Pose2 d = c.odom[i].ominus(c.odom[i - 1]), t = log.truth[i].ominus(log.truth[i - 1]);
    worst = std::max(worst, std::hypot(d.x - t.x, d.y - t.y));
  }
  EXPECT_LT(worst, 0.01);
}

TEST(OdometrySource, KeepsTheScansOwnOdometryWhenItIsBetter) {
  // The scans carry good odometry (5 mm / 0.003 rad of noise per scan), the messages' stamps
  // jitter by 60 ms (Intel's ipc stamps jitter like that).
  Log log(0.0);
  Rng rng(3);
  std::vector<Pose2> own = log.truth;
  for (auto& p : own) p = Pose2(p.x + rng.gaussian(0.005), p.y + rng.gaussian(0.005), p.theta + rng.gaussian(0.003));
  for (auto& m : log.messages) m.stamp += rng.gaussian(0.06);
  std::stable_sort(log.messages.begin(), log.messages.end(),
                   [](const OdomSample& a, const OdomSample& b) { return a.stamp < b.stamp; });
  const OdometryChoice c = chooseOdometry(own, log.messages, log.stamps, log.updates, log.corrected, 5.0);
  EXPECT_GT(c.own_error, 1e-6);
  EXPECT_FALSE(c.use_samples);
  EXPECT_TRUE(c.odom.empty());
  EXPECT_GT(c.best_error, c.own_error);
}

TEST(OdometrySource, TooFewUpdatesOrMessagesDecideNothing) {
  const Log log(0.1, 15.0);  // 15 updates, fewer than the 20 stretches needed
  EXPECT_FALSE(chooseOdometry(log.stale, log.messages, log.stamps, log.updates, log.corrected, 5.0).use_samples);
  const Log longer(0.1);
  EXPECT_FALSE(chooseOdometry(longer.stale, {longer.messages[0]}, longer.stamps, longer.updates, longer.corrected, 5.0)
                   .use_samples);
}
