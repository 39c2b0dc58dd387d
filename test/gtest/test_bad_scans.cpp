#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "mrslam/core/rbpf_slam.h"
#include "synthetic_world.h"

using namespace mrslam;

namespace {
class BadScans : public ::testing::Test {
 protected:
  void SetUp() override {
    opt_.particles = 10;
    opt_.xmin = opt_.ymin = -10;
    opt_.xmax = opt_.ymax = 10;
    opt_.linearUpdate = 0.5;
    slam_.reset(new RbpfSlam(opt_));
    slam_->setLogCallback([this](LogLevel l, const std::string& m) {
      if (l >= LogLevel::kWarn) warnings_.push_back(m);
    });
    ASSERT_EQ(slam_->processScan(scan(pose_, 1.0), pose_).status, ScanStatus::kInitialized);
    map0_ = slam_->map().data;
  }
  LaserScan scan(const Pose2& p, double t) { return mrslam_test::scanAt(mrslam_test::room(), p, t); }

  SlamOptions opt_;
  std::unique_ptr<RbpfSlam> slam_;
  std::vector<std::string> warnings_;
  std::vector<int8_t> map0_;
  Pose2 pose_{0.0, -1.0, 0.3};
};
}  // namespace

TEST_F(BadScans, ZeroLengthScanIsRejected) {
  LaserScan s = scan(pose_, 2.0);
  s.ranges.clear();
  EXPECT_EQ(slam_->processScan(s, pose_).status, ScanStatus::kRejectedEmpty);
  EXPECT_EQ(warnings_.size(), 1u);
  EXPECT_EQ(slam_->map().data, map0_);
}

TEST_F(BadScans, TimeGoingBackwardsIsRejected) {
  const Pose2 moved = pose_.oplus(Pose2(2.0, 0, 0));
  EXPECT_EQ(slam_->processScan(scan(moved, 0.5), moved).status, ScanStatus::kRejectedTimeBackwards);
  ASSERT_EQ(warnings_.size(), 1u);
  EXPECT_NE(warnings_[0].find("backwards"), std::string::npos);
  EXPECT_EQ(slam_->map().data, map0_);
  EXPECT_NEAR(slam_->bestPose().x, pose_.x, 1e-12);  // the motion was not applied
  // Time moving on again is fine.
  EXPECT_EQ(slam_->processScan(scan(moved, 3.0), moved).status, ScanStatus::kUpdated);
}

TEST_F(BadScans, AllNanScanAppliesMotionOnly) {
  LaserScan s = scan(pose_, 2.0);
  for (auto& r : s.ranges) r = std::numeric_limits<float>::quiet_NaN();
  const Pose2 moved = pose_.oplus(Pose2(1.5, 0, 0));
  const ScanResult r = slam_->processScan(s, moved);
  EXPECT_EQ(r.status, ScanStatus::kNoValidBeams);
  EXPECT_EQ(r.beams.nan, static_cast<int>(s.ranges.size()));
  EXPECT_EQ(slam_->map().data, map0_);
  EXPECT_NEAR(slam_->bestPose().x, moved.x, 0.5);
}

TEST_F(BadScans, InfAndNanBeamsDoNotCorruptTheMap) {
  const Pose2 moved = pose_.oplus(Pose2(0.6, 0, 0));
  LaserScan s = scan(moved, 2.0);
  for (size_t i = 0; i < s.ranges.size(); i += 3) s.ranges[i] = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 1; i < s.ranges.size(); i += 7) s.ranges[i] = std::numeric_limits<float>::infinity();
  for (size_t i = 2; i < s.ranges.size(); i += 11) s.ranges[i] = -std::numeric_limits<float>::infinity();
  const ScanResult r = slam_->processScan(s, moved);
  EXPECT_EQ(r.status, ScanStatus::kUpdated);
  EXPECT_GT(r.beams.nan, 0);
  EXPECT_GT(r.beams.free_only, 0);
  EXPECT_GT(r.beams.too_close, 0);
  EXPECT_LT(std::hypot(slam_->bestPose().x - moved.x, slam_->bestPose().y - moved.y), 0.1);
  for (int8_t v : slam_->map().data) ASSERT_TRUE(v == -1 || v == 0 || v == 100);
}

TEST_F(BadScans, BeamCountChangeIsHandled) {
  const Pose2 moved = pose_.oplus(Pose2(0.6, 0, 0));
  const LaserScan s = mrslam_test::scanAt(mrslam_test::room(), moved, 2.0, 181, M_PI);
  const ScanResult r = slam_->processScan(s, moved);
  EXPECT_EQ(r.status, ScanStatus::kUpdated);
  ASSERT_EQ(warnings_.size(), 1u);
  EXPECT_NE(warnings_[0].find("beam count"), std::string::npos);
  EXPECT_LT(std::hypot(slam_->bestPose().x - moved.x, slam_->bestPose().y - moved.y), 0.1);
}

TEST_F(BadScans, NonFiniteOdometryOrGeometryIsRejected) {
  Pose2 bad = pose_;
  bad.x = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(slam_->processScan(scan(pose_, 2.0), bad).status, ScanStatus::kRejectedBadOdometry);
  LaserScan s = scan(pose_, 2.5);
  s.angle_increment = std::numeric_limits<double>::infinity();
  EXPECT_EQ(slam_->processScan(s, pose_).status, ScanStatus::kRejectedBadGeometry);
  EXPECT_EQ(warnings_.size(), 2u);
  EXPECT_EQ(slam_->map().data, map0_);
  EXPECT_TRUE(slam_->bestPose().isFinite());
}

TEST_F(BadScans, OdometryJumpIsTakenAsAReset) {
  // Odometry that suddenly reads a kilometre away (a reset or a corrupt message): the particles
  // must not be thrown there, and the map must not grow to cover the jump.
  const Pose2 far = pose_.oplus(Pose2(1000.0, -800.0, 0.0));
  const ScanResult r = slam_->processScan(scan(pose_, 2.0), far);
  EXPECT_NE(r.status, ScanStatus::kRejectedBadOdometry);
  ASSERT_FALSE(warnings_.empty());
  EXPECT_NE(warnings_[0].find("odometry reset"), std::string::npos);
  EXPECT_LT(std::hypot(slam_->bestPose().x - pose_.x, slam_->bestPose().y - pose_.y), 0.1);
  // The new odometry frame is followed: a real 0.6 m step after the jump is tracked.
  const Pose2 moved = pose_.oplus(Pose2(0.6, 0.0, 0.0));
  EXPECT_EQ(slam_->processScan(scan(moved, 3.0), far.oplus(Pose2(0.6, 0.0, 0.0))).status, ScanStatus::kUpdated);
  EXPECT_LT(std::hypot(slam_->bestPose().x - moved.x, slam_->bestPose().y - moved.y), 0.1);
  const OccupancyGrid g = slam_->map();
  EXPECT_LT(static_cast<double>(g.width) * g.height, 1e7);
}

TEST(BadScansInit, FirstScanWithoutBeamsWaits) {
  SlamOptions opt;
  opt.particles = 3;
  RbpfSlam slam(opt);
  LaserScan s = mrslam_test::scanAt(mrslam_test::room(), Pose2(), 0.0);
  for (auto& r : s.ranges) r = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(slam.processScan(s, Pose2()).status, ScanStatus::kNoValidBeams);
  EXPECT_FALSE(slam.initialized());
  EXPECT_EQ(slam.processScan(mrslam_test::scanAt(mrslam_test::room(), Pose2(), 0.1), Pose2()).status,
            ScanStatus::kInitialized);
}
