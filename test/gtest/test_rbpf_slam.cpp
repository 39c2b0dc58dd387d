#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "mrslam/core/rbpf_slam.h"
#include "mrslam/core/track_monitor.h"
#include "synthetic_world.h"

using namespace mrslam;

namespace {

struct DriveResult {
  std::vector<Pose2> truth, estimate;
  std::vector<TrajectoryNode> trajectory;
  OccupancyGrid map;
  int updates = 0;
  int wide_updates = 0;  // updates where the wide search moved particles
  size_t tiles = 0, unique_tiles = 0;
  OdometryCalibration calibration;  // what the filter learnt of the odometry's error
  double max_step_error = 0.0;      // [m] largest error of the relative motion from the first step
};

// How the odometry of drive() errs: the default is a biased odometry (3 % scale, 1.7 deg/m).
struct DriveOdometry {
  double scale = 1.03;         // odometry step length / true step length
  double heading_bias = 0.003; // [rad] added to every step's turn
  int missed_turn_step = -1;   // at this step the robot turns missed_turn on the spot, unseen by the odometry
  double missed_turn = 0.0;    // [rad]
};

// Drives a 2 m radius circle inside the synthetic room with the odometry errors of @p odo.
DriveResult drive(SlamOptions opt, int steps = 120, const DriveOdometry& odo = DriveOdometry()) {
  RbpfSlam slam(opt);
  const auto world = mrslam_test::room();
  DriveResult run;
  Pose2 truth(-2.0, -2.5, 0.0), odom(10.0, 20.0, 1.0);
  for (int k = 0; k < steps; ++k) {
    const double v = 0.1, w = 0.05;
    const Pose2 step(v, 0.0, w);
    truth = truth.oplus(step);
    if (k == odo.missed_turn_step) truth = truth.oplus(Pose2(0.0, 0.0, odo.missed_turn));
    odom = odom.oplus(Pose2(odo.scale * v, 0.0, w + odo.heading_bias));
    const ScanResult r = slam.processScan(mrslam_test::scanAt(world, truth, 0.1 * k), odom);
    if (r.status == ScanStatus::kUpdated) run.updates++;
    if (r.wide_search_moved > 0) run.wide_updates++;
    run.truth.push_back(truth);
    run.estimate.push_back(slam.bestPose());
  }
  run.trajectory = slam.bestTrajectory();
  run.map = slam.map();
  run.calibration = slam.odometryCalibration();
  for (size_t k = 0; k < run.truth.size(); ++k) {
    const Pose2 dt = run.truth[k].ominus(run.truth.front()), de = run.estimate[k].ominus(run.estimate.front());
    run.max_step_error = std::max(run.max_step_error, std::hypot(de.x - dt.x, de.y - dt.y));
  }
  for (const auto& p : slam.particles()) {
    run.tiles += p.map.tileCount();
    run.unique_tiles += p.map.uniqueTileCount();
  }
  return run;
}

SlamOptions fastOptions() {
  SlamOptions opt;
  opt.particles = 10;
  opt.linearUpdate = 0.3;
  opt.angularUpdate = 0.3;
  opt.xmin = opt.ymin = -10;
  opt.xmax = opt.ymax = 10;
  return opt;
}

// Error of the relative motion from the first to the last step: translation [m], rotation [rad].
struct EndError {
  double trans, rot;
};
EndError endError(const DriveResult& run) {
  const Pose2 dt = run.truth.back().ominus(run.truth.front()), de = run.estimate.back().ominus(run.estimate.front());
  return {std::hypot(de.x - dt.x, de.y - dt.y), std::fabs(normalizeAngle(de.theta - dt.theta))};
}

// The map frame is the odometry frame at the first scan: compare relative motion. The biased
// odometry ends 0.36 rad off; the filter must stay within centimetres and a few degrees.
void expectTracks(const DriveResult& run, uint64_t seed) {
  EXPECT_GT(run.updates, 20);
  for (size_t k = 0; k < run.truth.size(); ++k) {
    const Pose2 dt = run.truth[k].ominus(run.truth.front()), de = run.estimate[k].ominus(run.estimate.front());
    ASSERT_LT(std::hypot(de.x - dt.x, de.y - dt.y), 0.3) << "seed " << seed << " step " << k;
    ASSERT_LT(std::fabs(normalizeAngle(de.theta - dt.theta)), 0.2) << "seed " << seed << " step " << k;
  }
  const EndError end = endError(run);
  EXPECT_LT(end.trans, 0.15) << "seed " << seed;
  EXPECT_LT(end.rot, 0.06) << "seed " << seed;
}

}  // namespace

TEST(RbpfSlam, TracksBetterThanDriftingOdometry) {
  for (uint64_t seed = 0; seed < 2; ++seed) {
    SlamOptions opt = fastOptions();
    opt.seed = seed;
    const DriveResult run = drive(opt);
    expectTracks(run, seed);
    if (seed > 0) continue;
    // One trajectory node per processed scan (+ the first).
    EXPECT_EQ(static_cast<int>(run.trajectory.size()), run.updates + 1);
    for (size_t i = 1; i < run.trajectory.size(); ++i) EXPECT_GT(run.trajectory[i].seq, run.trajectory[i - 1].seq);
  }
}

TEST(RbpfSlam, OdometryPriorAndRefinementTrackAsWell) {
  // The two options off by default (proposal_prior, match_refinement): the same drive, the same
  // bounds as without them.
  for (uint64_t seed = 0; seed < 2; ++seed) {
    SlamOptions opt = fastOptions();
    opt.seed = seed;
    opt.proposal_prior = true;
    opt.match_refinement = true;
    const DriveResult run = drive(opt);
    expectTracks(run, seed);
  }
}

TEST(RbpfSlam, ProposalAtMatchTracks) {
  // proposal_at_match (off by default): the pose is the matcher's optimum, the K samples only
  // weigh the particle. The same drifting-odometry drive and bounds.
  for (uint64_t seed = 0; seed < 2; ++seed) {
    SlamOptions opt = fastOptions();
    opt.seed = seed;
    opt.proposal_at_match = true;
    expectTracks(drive(opt), seed);
  }
}

TEST(RbpfSlam, ProposalAtMatchHoldsExactPosesOnExactData) {
  // Exact scans, exact odometry, no motion noise, one particle, a score that resolves sub-cell
  // errors (sigma = delta^2): the filter has nothing to correct, and with the pose at the
  // matcher's optimum it stays on the truth within the climber's resolution.
  SlamOptions opt = fastOptions();
  opt.particles = 1;
  opt.srr = opt.srt = opt.str = opt.stt = 0.0;
  opt.sigma = opt.delta * opt.delta;
  opt.proposal_at_match = true;
  RbpfSlam slam(opt);
  const auto world = mrslam_test::room();
  Pose2 truth(-2.0, -2.5, 0.0);
  Pose2 start, first;
  int updates = 0;
  for (int k = 0; k < 120; ++k) {
    truth = truth.oplus(Pose2(0.1, 0.0, 0.05));
    if (slam.processScan(mrslam_test::scanAt(world, truth, 0.1 * k), truth).status == ScanStatus::kUpdated) updates++;
    if (k == 0) {  // relative motion since the first scan
      start = truth;
      first = slam.bestPose();
    }
    const Pose2 dt = truth.ominus(start), de = slam.bestPose().ominus(first);
    // measured 0.008 m / 0.0031 rad at most; the sample mean (the default) drifts to 0.096 m / 0.030 rad
    ASSERT_LT(std::hypot(de.x - dt.x, de.y - dt.y), 0.02) << "step " << k;
    ASSERT_LT(std::fabs(normalizeAngle(de.theta - dt.theta)), 0.006) << "step " << k;
  }
  EXPECT_GT(updates, 20);
}

namespace {
// The drive() circle with exact odometry, except that at step 60 the robot turns 0.6 rad on the
// spot and the odometry misses it (a wheel slip).
DriveResult driveMissedTurn(const SlamOptions& opt) {
  DriveOdometry odo;
  odo.scale = 1.0;
  odo.heading_bias = 0.0;
  odo.missed_turn_step = 60;
  odo.missed_turn = 0.6;
  return drive(opt, 120, odo);
}
}  // namespace

TEST(RbpfSlam, WideSearchRecoversATurnTheOdometryMissed) {
  for (uint64_t seed = 0; seed < 2; ++seed) {
    SlamOptions opt = fastOptions();
    opt.seed = seed;
    const DriveResult with = driveMissedTurn(opt);
    EXPECT_GE(with.wide_updates, 1) << "seed " << seed;
    // the bounds of the drifting-odometry drive (expectTracks)
    EXPECT_LT(endError(with).trans, 0.15) << "seed " << seed;
    EXPECT_LT(endError(with).rot, 0.06) << "seed " << seed;
    opt.wide_search = false;  // GMapping's matcher alone: the 34 degrees stay in the estimate
    const DriveResult without = driveMissedTurn(opt);
    EXPECT_EQ(without.wide_updates, 0);
    EXPECT_GT(endError(without).rot, 0.3) << "seed " << seed;
    EXPECT_GT(endError(without).trans, 1.0) << "seed " << seed;
  }
  // Same seed, same result on one thread as on two, with the wide search moving particles.
  SlamOptions one = fastOptions(), two = fastOptions();
  one.threads = 1;
  two.threads = 2;
  const DriveResult a = driveMissedTurn(one), b = driveMissedTurn(two);
  EXPECT_GE(a.wide_updates, 1);
  EXPECT_EQ(a.wide_updates, b.wide_updates);
  EXPECT_EQ(endError(a).trans, endError(b).trans);
  EXPECT_EQ(endError(a).rot, endError(b).rot);
}

TEST(RbpfSlam, WideSearchNeverRunsWhileScansMatch) {
  // The drifting-odometry drive matches every scan: the wide search never moves a particle, and
  // the result is the same with it off.
  SlamOptions on = fastOptions(), off = fastOptions();
  off.wide_search = false;
  const DriveResult a = drive(on), b = drive(off);
  ASSERT_EQ(a.estimate.size(), b.estimate.size());
  for (size_t k = 0; k < a.estimate.size(); ++k) {
    EXPECT_EQ(a.estimate[k].x, b.estimate[k].x);
    EXPECT_EQ(a.estimate[k].y, b.estimate[k].y);
    EXPECT_EQ(a.estimate[k].theta, b.estimate[k].theta);
  }
}

TEST(RbpfSlam, OdometryCalibrationLearnsTheDrivesBias) {
  // Three laps (36 m): the filter learns the biased odometry's error (3 % too much travel,
  // 0.003 rad too much turn per 0.1 m step) from its own corrections, and tracks within the
  // per-step bound of expectTracks, also when the particles move by the calibrated odometry.
  for (int variant = 0; variant < 3; ++variant) {
    SlamOptions opt = fastOptions();
    const uint64_t seed = variant == 1 ? 1 : 0;
    opt.calibrate_motion = variant == 2;  // seed 0 again, the particles moved by the calibration
    opt.seed = seed;
    const DriveResult run = drive(opt, 360);
    EXPECT_GT(run.calibration.used(), 100) << "seed " << seed;
    const Pose2 odom_step(1.03 * 0.1, 0.0, 0.053), true_step(0.1, 0.0, 0.05);
    const Pose2 c = run.calibration.apply(odom_step);
    // Travel: the raw step is 3 mm long, the calibrated one less than 2 mm; the turn: 3 mrad too
    // much raw, less than half of it calibrated (the prior still holds some back).
    EXPECT_LT(std::fabs(c.x - true_step.x), 0.6 * std::fabs(odom_step.x - true_step.x)) << "seed " << seed;
    EXPECT_LT(std::fabs(c.theta - true_step.theta), 0.5 * std::fabs(odom_step.theta - true_step.theta))
        << "seed " << seed;
    EXPECT_LT(run.max_step_error, 0.3) << "seed " << seed;
  }
  // With calibrate_odometry off the model stays empty.
  SlamOptions off = fastOptions();
  off.calibrate_odometry = false;
  EXPECT_EQ(drive(off).calibration.used(), 0);
}

TEST(RbpfSlam, MapHasRoomStructure) {
  const DriveResult run = drive(fastOptions(), 60);
  int occ = 0, free = 0, unknown = 0;
  for (int8_t v : run.map.data) (v == 100 ? occ : v == 0 ? free : unknown)++;
  EXPECT_GT(occ, 200);
  EXPECT_GT(free, 5000);
  EXPECT_GT(unknown, 0);
}

TEST(RbpfSlam, SameSeedSameResultRegardlessOfThreads) {
  SlamOptions a = fastOptions();
  a.threads = 1;
  a.seed = 5;
  SlamOptions b = a;
  b.threads = 2;
  const DriveResult ra = drive(a, 50), rb = drive(b, 50);
  ASSERT_EQ(ra.estimate.size(), rb.estimate.size());
  for (size_t i = 0; i < ra.estimate.size(); ++i) {
    EXPECT_EQ(ra.estimate[i].x, rb.estimate[i].x);
    EXPECT_EQ(ra.estimate[i].theta, rb.estimate[i].theta);
  }
  EXPECT_EQ(ra.map.data, rb.map.data);
  SlamOptions c = a;
  c.seed = 6;
  const DriveResult rc = drive(c, 50);
  EXPECT_NE(ra.estimate.back().x, rc.estimate.back().x);
}

TEST(RbpfSlam, ParticlesShareMapTiles) {
  SlamOptions opt = fastOptions();
  opt.particles = 20;
  opt.maxUrange = 2.0;         // each scan touches few tiles, as in a map much larger than the sensor range
  opt.resampleThreshold = 1.0;  // resample at every update
  const DriveResult run = drive(opt, 120);
  // Tiles written since the last resampling are a particle's own; all older ones are shared.
  EXPECT_LT(run.unique_tiles, run.tiles / 2);
}

TEST(RbpfSlam, ResamplesWhenNeffDrops) {
  SlamOptions opt = fastOptions();
  opt.resampleThreshold = 1.0;  // always below N: resample at every update
  RbpfSlam slam(opt);
  const auto world = mrslam_test::room();
  Pose2 p(0, -2, 0);
  slam.processScan(mrslam_test::scanAt(world, p, 0), p);
  bool resampled = false;
  for (int k = 1; k < 10 && !resampled; ++k) {
    p = p.oplus(Pose2(0.1, 0, 0.05));
    const ScanResult r = slam.processScan(mrslam_test::scanAt(world, p, k), p);
    if (r.status == ScanStatus::kUpdated) {
      resampled = r.resampled;
      EXPECT_LE(r.neff, opt.particles + 1e-9);
      EXPECT_GE(r.neff, 1.0 - 1e-9);
    }
  }
  EXPECT_TRUE(resampled);
  EXPECT_GE(slam.resamplings(), 1u);
  EXPECT_NEAR(slam.weightEntropy(), std::log(static_cast<double>(opt.particles)), 1e-9);
}

TEST(RbpfSlam, MapToOdomComposesWithOdometry) {
  SlamOptions opt = fastOptions();
  RbpfSlam slam(opt);
  const auto world = mrslam_test::room();
  const Pose2 odom(4.0, -3.0, 2.0);
  slam.processScan(mrslam_test::scanAt(world, Pose2(), 0), odom);
  const Pose2 m2o = slam.mapToOdom();
  const Pose2 base = m2o.oplus(odom);
  EXPECT_NEAR(base.x, slam.bestPose().x, 1e-9);
  EXPECT_NEAR(base.y, slam.bestPose().y, 1e-9);
  EXPECT_NEAR(normalizeAngle(base.theta - slam.bestPose().theta), 0.0, 1e-9);
}

TEST(RbpfSlam, MapToOdomFollowsTheCalibratedOdometryBetweenUpdates) {
  // With calibrate_odometry, map -> odom places the robot at the best particle's last update pose
  // moved on by the calibrated odometry since then. On the last of three laps of the biased
  // odometry (3 % scale, 0.003 rad per step) that motion since the update is closer to the true
  // motion than the raw odometry's.
  RbpfSlam slam(fastOptions());
  const auto world = mrslam_test::room();
  Pose2 truth(-2.0, -2.5, 0.0), odom(10.0, 20.0, 1.0), odom_at_update, truth_at_update;
  double err_cal = 0.0, err_raw = 0.0;
  int between = 0;
  for (int k = 0; k < 360; ++k) {
    truth = truth.oplus(Pose2(0.1, 0.0, 0.05));
    odom = odom.oplus(Pose2(1.03 * 0.1, 0.0, 0.05 + 0.003));
    const ScanResult r = slam.processScan(mrslam_test::scanAt(world, truth, 0.1 * k), odom);
    if (r.status == ScanStatus::kUpdated || r.status == ScanStatus::kInitialized) {
      odom_at_update = odom;
      truth_at_update = truth;
      continue;
    }
    const Particle& b = slam.particles()[slam.bestParticleIndex()];
    const Pose2 base = slam.mapToOdom().oplus(odom);
    const Pose2 want = b.node->pose.oplus(slam.odometryCalibration().apply(odom.ominus(odom_at_update)));
    ASSERT_NEAR(base.x, want.x, 1e-9);
    ASSERT_NEAR(base.y, want.y, 1e-9);
    ASSERT_NEAR(normalizeAngle(base.theta - want.theta), 0.0, 1e-9);
    if (k < 240) continue;
    const Pose2 t = truth.ominus(truth_at_update), c = base.ominus(b.node->pose), o = odom.ominus(odom_at_update);
    err_cal += std::hypot(c.x - t.x, c.y - t.y) + std::fabs(normalizeAngle(c.theta - t.theta));
    err_raw += std::hypot(o.x - t.x, o.y - t.y) + std::fabs(normalizeAngle(o.theta - t.theta));
    ++between;
  }
  EXPECT_GT(between, 20);
  EXPECT_LT(err_cal, 0.7 * err_raw);
}

TEST(RbpfSlam, MapToOdomIgnoresTheCalibrationAcrossAnOdometryReset) {
  // After an odometry reset the odometry since the last update means nothing: map -> odom comes
  // from the best particle's pose, and the stretch is not learnt.
  RbpfSlam slam(fastOptions());
  const auto world = mrslam_test::room();
  Pose2 truth(-2.0, -2.5, 0.0), odom(10.0, 20.0, 1.0);
  for (int k = 0; k < 60; ++k) {
    truth = truth.oplus(Pose2(0.1, 0.0, 0.05));
    odom = odom.oplus(Pose2(0.1, 0.0, 0.05));
    slam.processScan(mrslam_test::scanAt(world, truth, 0.1 * k), odom);
  }
  const int used = slam.odometryCalibration().used();
  odom = Pose2(500.0, -300.0, 0.3);  // reset: a jump of hundreds of metres
  truth = truth.oplus(Pose2(0.05, 0.0, 0.0));
  slam.processScan(mrslam_test::scanAt(world, truth, 6.0), odom);
  const Pose2 base = slam.mapToOdom().oplus(odom);
  EXPECT_NEAR(base.x, slam.bestPose().x, 1e-9);
  EXPECT_NEAR(base.y, slam.bestPose().y, 1e-9);
  // The first update after the reset does not learn the stretch across it.
  for (int k = 0; k < 12; ++k) {
    truth = truth.oplus(Pose2(0.1, 0.0, 0.05));
    odom = odom.oplus(Pose2(0.1, 0.0, 0.05));
    const ScanResult r = slam.processScan(mrslam_test::scanAt(world, truth, 6.1 + 0.1 * k), odom);
    if (r.status == ScanStatus::kUpdated) break;
  }
  EXPECT_EQ(slam.odometryCalibration().used(), used);
}

TEST(RbpfSlam, InvalidOptionsThrow) {
  SlamOptions opt;
  opt.particles = 0;
  EXPECT_THROW(RbpfSlam{opt}, std::invalid_argument);
}

TEST(TrackMonitor, FlagsSustainedLowScoresOnce) {
  TrackMonitor m;
  ScanResult good, bad;
  good.status = bad.status = ScanStatus::kUpdated;
  good.score_ratio = 0.9;
  good.neff = bad.neff = 20;
  bad.score_ratio = 0.1;
  std::string reason;
  for (int i = 0; i < 9; ++i) EXPECT_FALSE(m.feed(bad, 30, &reason));
  EXPECT_FALSE(m.feed(good, 30, &reason));  // a good update resets the run
  for (int i = 0; i < 9; ++i) EXPECT_FALSE(m.feed(bad, 30, &reason));
  EXPECT_TRUE(m.feed(bad, 30, &reason));
  EXPECT_NE(reason.find("scores"), std::string::npos);
  EXPECT_FALSE(m.feed(bad, 30, &reason));  // same episode
  EXPECT_TRUE(m.lost());
  EXPECT_EQ(m.episodes(), 1);
  ScanResult motion = bad;
  motion.status = ScanStatus::kMotionOnly;  // only updates count
  EXPECT_FALSE(m.feed(motion, 30, &reason));
}

TEST(TrackMonitor, RecordsEpisodeIntervalsAndRecovery) {
  TrackMonitor m;
  ScanResult good, bad, motion;
  good.status = bad.status = ScanStatus::kUpdated;
  motion.status = ScanStatus::kMotionOnly;
  good.score_ratio = 0.9;
  bad.score_ratio = 0.1;
  good.neff = bad.neff = motion.neff = 20;
  std::string reason;
  uint64_t index = 0;
  auto feed = [&](const ScanResult& r) { return m.feed(r, 30, &reason, 100.0 + index++); };
  for (int i = 0; i < 5; ++i) feed(good);
  for (int i = 0; i < 9; ++i) EXPECT_FALSE(feed(bad));
  EXPECT_TRUE(feed(bad));  // index 14 raises the flag
  ASSERT_EQ(m.intervals().size(), 1u);
  EXPECT_TRUE(m.intervals()[0].open);
  EXPECT_EQ(m.intervals()[0].start_scan, 14u);
  EXPECT_DOUBLE_EQ(m.intervals()[0].start_stamp, 114.0);
  feed(motion);  // motion-only scans neither end nor extend an episode
  EXPECT_TRUE(m.intervals()[0].open);
  EXPECT_FALSE(m.justRecovered());
  feed(good);  // index 16 ends it
  EXPECT_TRUE(m.justRecovered());
  EXPECT_FALSE(m.intervals()[0].open);
  EXPECT_EQ(m.intervals()[0].end_scan, 16u);
  EXPECT_DOUBLE_EQ(m.intervals()[0].end_stamp, 116.0);
  EXPECT_EQ(m.intervals()[0].reason, reason);
  feed(good);
  EXPECT_FALSE(m.justRecovered());
  for (int i = 0; i < 10; ++i) feed(bad);
  EXPECT_EQ(m.episodes(), 2);
  EXPECT_TRUE(m.intervals()[1].open);
}

TEST(TrackMonitor, FlagsNeffCollapse) {
  TrackMonitor m;
  ScanResult r;
  r.status = ScanStatus::kUpdated;
  r.score_ratio = 0.9;
  r.neff = 1.5;
  std::string reason;
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(m.feed(r, 30, &reason));
  EXPECT_TRUE(m.feed(r, 30, &reason));
  EXPECT_NE(reason.find("effective sample size"), std::string::npos);
}

TEST(TrackMonitor, FlagsDepletionThatResamplingHides) {
  // Neff collapses to 0.2 N at every other update and the resampling resets it: never five
  // collapsed updates in a row, but a window mean of 0.3 N.
  TrackMonitor m;
  ScanResult low, high;
  low.status = high.status = ScanStatus::kUpdated;
  low.score_ratio = high.score_ratio = 0.9;
  low.neff = 0.2 * 30;
  high.neff = 0.4 * 30;
  std::string reason;
  for (int i = 0; i < 19; ++i) EXPECT_FALSE(m.feed(i % 2 ? high : low, 30, &reason)) << i;
  EXPECT_TRUE(m.feed(high, 30, &reason));  // the 20th fills the window: mean 0.3 N
  EXPECT_NE(reason.find("particle depletion"), std::string::npos) << reason;
  EXPECT_NE(reason.find("0.30 N"), std::string::npos) << reason;
  // A mean back above the threshold but below the recovery level is the same episode.
  ScanResult mid = high;
  mid.neff = 0.45 * 30;
  for (int i = 0; i < 20; ++i) {
    EXPECT_FALSE(m.feed(mid, 30, &reason));
    EXPECT_FALSE(m.justRecovered());
  }
  EXPECT_TRUE(m.intervals()[0].open);
  // Healthy updates lift the mean again and end the episode.
  ScanResult good = high;
  good.neff = 0.9 * 30;
  bool recovered = false;
  for (int i = 0; i < 20 && !recovered; ++i) {
    m.feed(good, 30, &reason);
    recovered = m.justRecovered();
  }
  EXPECT_TRUE(recovered);
  EXPECT_EQ(m.episodes(), 1);
}

TEST(TrackMonitor, HealthyResamplingIsNotDepletion) {
  // GMapping's normal cycle: Neff decays from N by 10 % per update and resamples below N / 2.
  TrackMonitor m;
  ScanResult r;
  r.status = ScanStatus::kUpdated;
  r.score_ratio = 0.9;
  double neff = 30;
  for (int i = 0; i < 200; ++i) {
    neff *= 0.9;
    r.neff = neff;
    EXPECT_FALSE(m.feed(r, 30, nullptr)) << i;
    if (neff < 15) neff = 30;
  }
  EXPECT_FALSE(m.lost());
}

TEST(MapConflictMonitor, FlagsSustainedBeamsThroughWalls) {
  MapConflictMonitor m;  // > 25 % over 3 updates
  ScanResult ok, through, motion;
  ok.status = through.status = ScanStatus::kUpdated;
  motion.status = ScanStatus::kMotionOnly;
  ok.beams.hits = through.beams.hits = motion.beams.hits = 300;
  ok.beams.free_only = through.beams.free_only = motion.beams.free_only = 100;
  ok.crossing_beams = 40;        // 10 %: a doorway or glass, as on every log that maps well
  through.crossing_beams = 160;  // 40 %
  motion.crossing_beams = 400;   // not an update: ignored
  std::string msg;
  for (int i = 0; i < 50; ++i) EXPECT_FALSE(m.feed(ok, &msg));
  EXPECT_FALSE(m.feed(motion, &msg));
  EXPECT_FALSE(m.feed(through, &msg));  // mean 20 %
  EXPECT_TRUE(m.feed(through, &msg));   // mean 30 %
  EXPECT_NE(msg.find("30 % of the beams passed through walls"), std::string::npos) << msg;
  EXPECT_FALSE(m.feed(through, &msg));  // same episode
  ASSERT_EQ(m.episodes(), 1);
  EXPECT_EQ(m.intervals()[0].start_scan, 52u);
  EXPECT_TRUE(m.intervals()[0].open);
  for (int i = 0; i < 3; ++i) m.feed(ok, &msg);
  EXPECT_FALSE(m.intervals()[0].open);
  // A single bad update among good ones is not an episode.
  EXPECT_FALSE(m.feed(through, &msg));
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(m.feed(ok, &msg));
  EXPECT_EQ(m.episodes(), 1);
}

TEST(RbpfSlam, GarbageScansLoseTrack) {
  SlamOptions opt = fastOptions();
  RbpfSlam slam(opt);
  TrackMonitor monitor;
  Rng rng(9);
  Pose2 p(-2.0, -2.5, 0.0);
  slam.processScan(mrslam_test::scanAt(mrslam_test::room(), p, 0.0), p);
  bool lost = false;
  for (int k = 1; k < 120 && !lost; ++k) {
    p = p.oplus(Pose2(0.1, 0.0, 0.05));
    LaserScan s = mrslam_test::scanAt(mrslam_test::room(), p, 0.1 * k);
    for (auto& r : s.ranges) r = static_cast<float>(0.5 + 7.5 * rng.uniform());  // a broken sensor
    lost = monitor.feed(slam.processScan(s, p), opt.particles, nullptr);
  }
  EXPECT_TRUE(lost);
  ASSERT_EQ(monitor.intervals().size(), 1u);
  EXPECT_NE(monitor.intervals()[0].reason.find("scores stayed low"), std::string::npos);
}

// A featureless corridor (two long parallel walls, no end in range) with odometry that
// under-reports motion: the scans match at every update, so the filter must not cry wolf even
// though the along-corridor position is unobservable.
TEST(RbpfSlam, FeaturelessCorridorIsNotLostTrack) {
  SlamOptions opt = fastOptions();
  opt.maxUrange = 6.0;
  RbpfSlam slam(opt);
  TrackMonitor monitor;
  std::vector<mrslam_test::Segment> corridor = {{-50.0, -1.0, 50.0, -1.0}, {-50.0, 1.0, 50.0, 1.0}};
  Pose2 p(0.0, 0.0, 0.0), odom = p;
  for (int k = 0; k < 150; ++k) {
    LaserScan s = mrslam_test::scanAt(corridor, p, 0.1 * k);
    s.range_max = 6.0;
    for (auto& r : s.ranges)
      if (r > 6.0) r = std::numeric_limits<float>::infinity();
    monitor.feed(slam.processScan(s, odom), opt.particles, nullptr);
    p = p.oplus(Pose2(0.1, 0.0, 0.0));
    odom = odom.oplus(Pose2(0.07, 0.0, 0.0));
  }
  EXPECT_GT(slam.updates(), 5u);
  EXPECT_FALSE(monitor.lost());
}

TEST(RbpfSlam, InitialExtentIsAroundTheFirstPose) {
  SlamOptions opt = fastOptions();  // extent -10..10
  RbpfSlam slam(opt);
  const Pose2 far(500.0, -300.0, 0.0);
  // The scan is simulated in the room frame; odometry says the robot is far from the origin.
  slam.processScan(mrslam_test::scanAt(mrslam_test::room(), Pose2(), 0.0), far);
  const OccupancyGrid g = slam.map();
  EXPECT_LE(g.width * g.resolution, 25.0);
  EXPECT_LE(g.height * g.resolution, 25.0);
  EXPECT_LE(g.origin_x, far.x - 9.9);
  EXPECT_GE(g.origin_x + g.width * g.resolution, far.x + 9.9);
}
