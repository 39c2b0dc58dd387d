#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "mrslam/core/scan_matcher.h"
#include "synthetic_world.h"

using mrslam::GridMap;
using mrslam::LaserScan;
using mrslam::Pose2;
using mrslam::ScanMatcher;
using mrslam::SlamOptions;

namespace {
GridMap mapFrom(const ScanMatcher& sm, const std::vector<Pose2>& poses) {
  GridMap m(0.05, -6, -6, 6, 6);
  const auto world = mrslam_test::room();
  for (const auto& p : poses) sm.registerScan(&m, p, sm.prepare(mrslam_test::scanAt(world, p, 0), Pose2()));
  return m;
}
}  // namespace

TEST(ScanMatcher, RecoversKnownOffset) {
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const Pose2 truth(0.3, -0.5, 0.4);
  const GridMap m = mapFrom(sm, {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6)});
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  const Pose2 init(truth.x + 0.1, truth.y - 0.05, truth.theta + 3.0 * M_PI / 180);
  Pose2 best;
  const double s = sm.optimize(m, init, scan, &best);
  EXPECT_GT(s, sm.score(m, init, scan));
  EXPECT_NEAR(best.x, truth.x, 0.02);
  EXPECT_NEAR(best.y, truth.y, 0.02);
  EXPECT_NEAR(best.theta, truth.theta, 0.5 * M_PI / 180);
  // At the truth almost every beam finds its obstacle.
  EXPECT_GT(sm.score(m, truth, scan) / scan.match.size(), 0.8);
}

TEST(ScanMatcher, WideSearchFindsWhatTheHillClimbCannotReach) {
  // A guess 35 degrees and 0.6 m off (a turn the odometry missed): the hill climber settles on
  // a wrong local optimum, the wide search on the truth.
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const GridMap m = mapFrom(sm, {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6)});
  const Pose2 truths[] = {{0.3, -0.5, 0.4}, {-2, 1, 2.0}, {2.8, 3.0, -2.2}};
  for (const Pose2& truth : truths) {
    const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
    const Pose2 init(truth.x - 0.5, truth.y + 0.3, truth.theta + 35.0 * M_PI / 180);
    Pose2 climbed, searched;
    const double s_climb = sm.optimize(m, init, scan, &climbed);
    const double s_wide = sm.wideSearch(m, init, scan, 1.0, 0.8, &searched);
    EXPECT_GT(std::fabs(mrslam::normalizeAngle(climbed.theta - truth.theta)), 5.0 * M_PI / 180);
    EXPECT_GT(s_wide, 1.5 * s_climb);
    EXPECT_NEAR(s_wide, sm.score(m, searched, scan), 1e-9);  // the returned score is the pose's
    EXPECT_NEAR(searched.x, truth.x, 0.02);
    EXPECT_NEAR(searched.y, truth.y, 0.02);
    EXPECT_NEAR(searched.theta, truth.theta, 0.5 * M_PI / 180);
  }
  // Outside its window it cannot help: the best it finds scores far below the truth.
  const Pose2 truth(0.3, -0.5, 0.4);
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  Pose2 far;
  const double s_far = sm.wideSearch(m, Pose2(truth.x, truth.y, truth.theta + 1.5), scan, 0.3, 0.3, &far);
  EXPECT_LT(s_far, 0.8 * sm.score(m, truth, scan));
}

TEST(ScanMatcher, WideSearchSeesThatACorridorFitsManyPlaces) {
  // Two parallel walls 2 m apart, 40 m long, their ends out of the laser's range: shifted along
  // the corridor the scan fits just as well, so a distinct place scores nearly the best score
  // (the filter then refuses the move: RbpfSlam::kWideSearchMaxRunnerUp). In the room it does not.
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const std::vector<mrslam_test::Segment> corridor = {{-20, -1, 20, -1}, {-20, 1, 20, 1}};
  GridMap m(0.05, -25, -5, 25, 5);
  for (double x = -4; x <= 4; x += 1.0) {
    mrslam::LaserScan sc = mrslam_test::scanAt(corridor, Pose2(x, 0, 0), 0);
    for (float& r : sc.ranges) if (r > 8.0f) r = std::numeric_limits<float>::infinity();  // ends unseen
    sm.registerScan(&m, Pose2(x, 0, 0), sm.prepare(sc, Pose2()));
  }
  mrslam::LaserScan sc = mrslam_test::scanAt(corridor, Pose2(0.3, 0.1, 0.05), 1);
  for (float& r : sc.ranges) if (r > 8.0f) r = std::numeric_limits<float>::infinity();
  const auto scan = sm.prepare(sc, Pose2());
  Pose2 best;
  double runner_up = 0.0;
  sm.wideSearch(m, Pose2(0.9, 0.4, 0.4), scan, 1.0, 0.8, &best, &runner_up);
  EXPECT_GT(runner_up, 0.9);
  EXPECT_NEAR(best.y, 0.1, 0.03);  // across the corridor it is well determined
  EXPECT_NEAR(best.theta, 0.05, 0.01);

  const GridMap room = mapFrom(sm, {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6)});
  const Pose2 truth(0.3, -0.5, 0.4);
  const auto rscan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  double room_runner_up = 1.0;
  sm.wideSearch(room, Pose2(truth.x - 0.5, truth.y + 0.3, truth.theta + 0.6), rscan, 1.0, 0.8, &best, &room_runner_up);
  EXPECT_LT(room_runner_up, 0.8);
}

TEST(ScanMatcher, WideSearchKeepsAMatchedScanWhereItIs) {
  // From a good guess the wide search returns the hill climber's answer or a better one nearby:
  // never a different place of the room.
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const GridMap m = mapFrom(sm, {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6)});
  const Pose2 truth(-0.7, 0.9, -1.2);
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  const Pose2 init(truth.x + 0.05, truth.y - 0.03, truth.theta + 0.02);
  Pose2 climbed, searched;
  const double s_climb = sm.optimize(m, init, scan, &climbed);
  EXPECT_GE(sm.wideSearch(m, init, scan, 1.0, 0.8, &searched), s_climb);
  EXPECT_NEAR(searched.x, truth.x, 0.02);
  EXPECT_NEAR(searched.y, truth.y, 0.02);
  EXPECT_NEAR(searched.theta, truth.theta, 0.5 * M_PI / 180);
}

TEST(ScanMatcher, RefinementNeverLowersTheScoreAndSharpensThePose) {
  // The same hill climb with and without the Gauss-Newton refinement, from the same wrong start,
  // at eight poses of the synthetic room (map from five scans: mean hit points along the walls).
  SlamOptions on, off;
  on.match_refinement = true;
  off.match_refinement = false;
  const ScanMatcher sm_on(on), sm_off(off);
  const GridMap m = mapFrom(sm_off, {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6), Pose2(3, 2, 2.5),
                                     Pose2(-3, -1, -2)});
  const Pose2 truths[] = {{0.3, -0.5, 0.4}, {-2, 1, 2.0},     {3.5, -2, -1.0},  {-0.5, -2.5, 0.1},
                          {2.8, 3.0, -2.2}, {-3.8, 0.5, 0.9}, {0.2, 1.7, 3.0},  {4.0, 0.0, 1.6}};
  double trans_on = 0, trans_off = 0, rot_on = 0, rot_off = 0;
  for (const Pose2& t : truths) {
    const auto scan = sm_off.prepare(mrslam_test::scanAt(mrslam_test::room(), t, 1), Pose2());
    const Pose2 init(t.x + 0.1, t.y - 0.05, t.theta + 3.0 * M_PI / 180);
    Pose2 b_on, b_off;
    const double s_on = sm_on.optimize(m, init, scan, &b_on), s_off = sm_off.optimize(m, init, scan, &b_off);
    EXPECT_GE(s_on, s_off);
    EXPECT_NEAR(s_on, sm_on.score(m, b_on, scan), 1e-9);  // the returned score is the pose's
    trans_on += std::hypot(b_on.x - t.x, b_on.y - t.y);
    trans_off += std::hypot(b_off.x - t.x, b_off.y - t.y);
    rot_on += std::fabs(mrslam::normalizeAngle(b_on.theta - t.theta));
    rot_off += std::fabs(mrslam::normalizeAngle(b_off.theta - t.theta));
  }
  EXPECT_LE(trans_on, trans_off);
  EXPECT_LT(rot_on, rot_off);
  EXPECT_LT(trans_on / 8, 0.01);
}

TEST(ScanMatcher, LikelihoodPeaksAtTruth) {
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const Pose2 truth(-0.7, 0.9, -1.2);
  const GridMap m = mapFrom(sm, {truth});
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  double l0, s0, l1, s1;
  sm.likelihoodAndScore(m, truth, scan, &l0, &s0);
  sm.likelihoodAndScore(m, Pose2(truth.x + 0.2, truth.y, truth.theta), scan, &l1, &s1);
  EXPECT_GT(l0, l1);
  EXPECT_GT(s0, s1);
  EXPECT_LE(l0, 0.0);
}

TEST(ScanMatcher, LaserMountingIsApplied) {
  SlamOptions opt;
  const ScanMatcher sm(opt);
  const Pose2 mount(0.2, 0.0, M_PI);  // backwards-looking laser 20 cm ahead of the base
  const Pose2 base(0.1, 0.2, 0.3);
  const Pose2 laser = base.oplus(mount);
  const GridMap m = mapFrom(sm, {laser, Pose2(0.5, 0.5, laser.theta)});
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), laser, 1), mount);
  Pose2 best;
  sm.optimize(m, Pose2(base.x + 0.05, base.y - 0.05, base.theta + 0.03), scan, &best);
  EXPECT_NEAR(best.x, base.x, 0.02);
  EXPECT_NEAR(best.y, base.y, 0.02);
  EXPECT_NEAR(best.theta, base.theta, 0.01);
}

TEST(ScanMatcher, PrepareClassifiesSpecialRanges) {
  SlamOptions opt;
  opt.maxUrange = 10.0;
  const ScanMatcher sm(opt);
  LaserScan s;
  s.angle_min = -0.5;
  s.angle_increment = 0.1;
  s.range_min = 0.1;
  s.range_max = 20.0;
  const float inf = std::numeric_limits<float>::infinity();
  s.ranges = {1.0f, std::nanf(""), inf, -inf, 0.0f, 0.05f, 15.0f, 25.0f, 5.0f};
  const auto p = sm.prepare(s, Pose2());
  EXPECT_EQ(p.stats.total, 9);
  EXPECT_EQ(p.stats.hits, 2);       // 1.0 and 5.0
  EXPECT_EQ(p.stats.nan, 1);
  EXPECT_EQ(p.stats.free_only, 2);  // +inf and 15 (beyond maxUrange, within range_max)
  EXPECT_EQ(p.stats.too_close, 3);  // -inf, 0, below range_min
  EXPECT_EQ(p.stats.too_far, 1);    // 25 > range_max - 0.01
  ASSERT_EQ(p.beams.size(), 4u);
  EXPECT_EQ(p.match.size(), 2u);
  // Free-only beams are cut at maxUrange.
  EXPECT_NEAR(std::hypot(p.beams[1].ex, p.beams[1].ey), 10.0, 1e-9);
  EXPECT_FALSE(p.beams[1].hit);
}

TEST(ScanMatcher, LskipThinsMatchingBeams) {
  SlamOptions opt;
  opt.lskip = 2;
  const ScanMatcher sm(opt);
  const auto p = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), Pose2(), 0), Pose2());
  EXPECT_EQ(p.match.size(), (p.stats.hits + 2) / 3u);
}

TEST(ScanMatcher, RegisterScanRayTracesFreeAndHit) {
  SlamOptions opt;
  const ScanMatcher sm(opt);
  GridMap m(0.05, -6, -6, 6, 6);
  const Pose2 p(0, 0, 0);
  sm.registerScan(&m, p, sm.prepare(mrslam_test::scanAt(mrslam_test::room(), p, 0), Pose2()));
  // Straight ahead: free until the wall at x = 5, hit at the wall.
  for (double x = 0.1; x < 4.9; x += 0.05) EXPECT_EQ(m.occupancy(m.worldToCell(x), 0), 0.0) << x;
  EXPECT_GT(m.occupancy(m.worldToCell(4.999), 0), 0.25);
  EXPECT_DOUBLE_EQ(m.occupancy(m.worldToCell(5.2), 0), -1.0);
  // Behind the laser (outside its 180 deg field of view) nothing is known.
  EXPECT_DOUBLE_EQ(m.occupancy(m.worldToCell(-2.0), 0), -1.0);
}

TEST(ScanMatcher, ConsistencySeparatesAKnownPlaceFromAMisplacedOne) {
  SlamOptions opt;
  const ScanMatcher sm(opt);
  // The room mapped from several poses, each seen more than kConflictMinVisits times.
  std::vector<Pose2> poses;
  for (int k = 0; k < 4; ++k)
    for (const Pose2& p : {Pose2(0, 0, 0), Pose2(-1, 0.5, 1.0), Pose2(0.5, -1.5, -0.6), Pose2(-2, -1, 2.5),
                           Pose2(3, 2, -2.0)})
      poses.push_back(p);
  const GridMap m = mapFrom(sm, poses);
  const Pose2 truth(0.3, -0.5, 0.4);
  const auto scan = sm.prepare(mrslam_test::scanAt(mrslam_test::room(), truth, 1), Pose2());
  int sup = 0, con = 0, cross = 0;
  sm.consistency(m, truth, scan, &sup, &con, &cross);
  // Where the map is right, the obstacles fall on known walls and no beam sees through one.
  EXPECT_GT(sup, 0.9 * scan.stats.hits);
  EXPECT_LT(con, 0.02 * scan.stats.hits);
  EXPECT_LT(cross, 0.02 * scan.stats.hits);
  // The same scan placed 0.6 m and 10 degrees off (a loop closed in the wrong place): its walls
  // lie in mapped free space and its beams pass through mapped walls.
  const Pose2 wrong(truth.x + 0.6, truth.y - 0.3, truth.theta + 10.0 * M_PI / 180);
  sm.consistency(m, wrong, scan, &sup, &con, &cross);
  EXPECT_GT(con, 0.3 * (sup + con));
  EXPECT_GT(cross, 0.1 * scan.stats.hits);
  // Unexplored space is neither: a scan placed outside the mapped room.
  const Pose2 outside(30.0, 30.0, 0.0);
  sm.consistency(m, outside, scan, &sup, &con, &cross);
  EXPECT_EQ(sup, 0);
  EXPECT_EQ(con, 0);
  EXPECT_EQ(cross, 0);
}
