// placeScans: scans between filter updates placed forward or smoothed between two corrected poses.
#include <gtest/gtest.h>

#include <cmath>

#include "mrslam/core/rng.h"
#include "mrslam/core/scan_placement.h"

using namespace mrslam;

namespace {
// A straight drive of 40 steps of 5 cm along x; the odometry over-reads distance by 10 % and
// drifts 0.4 deg per step in heading. Scans 0, 20 and 40 are "corrected" to the truth.
struct Drive {
  std::vector<Pose2> truth, odom;
  std::unordered_map<uint64_t, Pose2> corrected;
  Drive() {
    Pose2 t, o(3.0, -1.0, 0.7);  // the odometry frame differs from the map frame
    for (int i = 0; i <= 40; ++i) {
      truth.push_back(t);
      odom.push_back(o);
      t = t.oplus(Pose2(0.05, 0.0, 0.0));
      o = o.oplus(Pose2(0.055, 0.0, 0.007));
    }
    for (int i : {0, 20, 40}) corrected[i] = truth[i];
  }
};
double meanError(const std::vector<Pose2>& a, const std::vector<Pose2>& b) {
  double s = 0.0;
  for (size_t i = 0; i < a.size(); ++i) s += std::hypot(a[i].x - b[i].x, a[i].y - b[i].y);
  return s / a.size();
}
}  // namespace

TEST(ScanPlacement, CorrectedScansKeepTheirPose) {
  Drive d;
  for (Placement m : {Placement::kForward, Placement::kSmooth}) {
    const auto p = placeScans(d.odom, d.corrected, SlamOptions(), m);
    ASSERT_EQ(p.size(), d.odom.size());
    for (const auto& kv : d.corrected) {
      EXPECT_DOUBLE_EQ(p[kv.first].x, kv.second.x);
      EXPECT_DOUBLE_EQ(p[kv.first].y, kv.second.y);
    }
  }
}

TEST(ScanPlacement, ForwardIsOdometryFromTheLastCorrectedPose) {
  Drive d;
  const auto p = placeScans(d.odom, d.corrected, SlamOptions(), Placement::kForward);
  for (int j = 21; j < 40; ++j) {
    const Pose2 want = d.truth[20].oplus(d.odom[j].ominus(d.odom[20]));
    EXPECT_NEAR(p[j].x, want.x, 1e-12);
    EXPECT_NEAR(p[j].y, want.y, 1e-12);
    EXPECT_NEAR(normalizeAngle(p[j].theta - want.theta), 0.0, 1e-12);
  }
}

TEST(ScanPlacement, SmoothingRemovesMostOfTheDriftBetweenUpdates) {
  Drive d;
  const double fwd = meanError(placeScans(d.odom, d.corrected, SlamOptions(), Placement::kForward), d.truth);
  const auto sm = placeScans(d.odom, d.corrected, SlamOptions(), Placement::kSmooth);
  EXPECT_GT(fwd, 0.02);
  EXPECT_LT(meanError(sm, d.truth), 0.4 * fwd);
  // Continuity: no jump bigger than two odometry steps next to a corrected scan.
  for (int j : {19, 20, 21, 39}) EXPECT_LT(std::hypot(sm[j + 1].x - sm[j].x, sm[j + 1].y - sm[j].y), 0.11) << j;
}

TEST(ScanPlacement, CalibratedOdometryRemovesTheSystematicDrift) {
  // The Drive's odometry over-reads travel by 10 % and turns 0.007 rad per step too much; a
  // calibration that learnt it from corrected stretches of 1 to 20 steps (and turns on the spot)
  // places the scans between updates close to the truth, forward and smoothed.
  Drive d;
  OdometryCalibration cal(1e-6);
  for (int len = 1; len <= 20; ++len) {
    cal.add(d.odom[len].ominus(d.odom[0]), d.truth[len].ominus(d.truth[0]));
    cal.add(Pose2(0.0, 0.0, 0.3), Pose2(0.0, 0.0, 0.3));
  }
  std::unordered_map<uint64_t, OdometryCalibration> by_update{{0, cal}, {20, cal}, {40, cal}};
  // A linear model of whole increments cannot straighten the odometry's arc exactly (its
  // sideways bulge grows with the square of the length): forward 5.1 cm -> 1.1 cm mean error,
  // smoothed 1.2 cm -> 0.6 cm.
  for (Placement m : {Placement::kForward, Placement::kSmooth}) {
    const double raw = meanError(placeScans(d.odom, d.corrected, SlamOptions(), m), d.truth);
    const auto p = placeScans(d.odom, d.corrected, SlamOptions(), m, nullptr, nullptr, &by_update);
    EXPECT_LT(meanError(p, d.truth), (m == Placement::kForward ? 0.25 : 0.6) * raw) << static_cast<int>(m);
    for (const auto& kv : d.corrected) EXPECT_DOUBLE_EQ(p[kv.first].x, kv.second.x);
  }
  // Without a calibration for the update at 20, the scans after it are placed by raw odometry.
  by_update.erase(20);
  const auto p = placeScans(d.odom, d.corrected, SlamOptions(), Placement::kForward, nullptr, nullptr, &by_update);
  const Pose2 want = d.truth[20].oplus(d.odom[30].ominus(d.odom[20]));
  EXPECT_NEAR(p[30].x, want.x, 1e-12);
  EXPECT_NEAR(p[30].y, want.y, 1e-12);
}

TEST(ScanPlacement, SigmaGrowsAwayFromTheAnchorsAndVanishesAtThem) {
  Drive d;
  std::vector<double> sf, sfr, ss, ssr;
  placeScans(d.odom, d.corrected, SlamOptions(), Placement::kForward, &sf, &sfr);
  placeScans(d.odom, d.corrected, SlamOptions(), Placement::kSmooth, &ss, &ssr);
  EXPECT_EQ(ss[20], 0.0);
  EXPECT_GT(ss[30], ss[22]);   // the middle of an interval is the least certain
  EXPECT_GT(ss[30], ss[38]);
  EXPECT_GT(sf[38], sf[30]);   // forward only grows
  EXPECT_LT(ss[30], sf[30]);
}

TEST(ScanPlacement, BeforeTheFirstUpdateAndAfterTheLast) {
  Drive d;
  std::unordered_map<uint64_t, Pose2> c = {{5, d.truth[5]}, {20, d.truth[20]}};
  const auto p = placeScans(d.odom, c, SlamOptions(), Placement::kSmooth);
  for (int j = 0; j < 5; ++j) EXPECT_DOUBLE_EQ(p[j].x, d.odom[j].x);  // odometry frame
  const Pose2 want = d.truth[20].oplus(d.odom[33].ominus(d.odom[20]));  // forward after the last
  EXPECT_NEAR(p[33].x, want.x, 1e-12);
  EXPECT_NEAR(p[33].y, want.y, 1e-12);
}

TEST(ScanPlacement, NonFiniteOdometryHoldsThePreviousPose) {
  Drive d;
  d.odom[25] = Pose2(NAN, 0.0, 0.0);
  const auto p = placeScans(d.odom, d.corrected, SlamOptions(), Placement::kSmooth);
  EXPECT_TRUE(p[25].isFinite());
  EXPECT_DOUBLE_EQ(p[25].x, p[24].x);
  for (const auto& q : p) EXPECT_TRUE(q.isFinite());
}
