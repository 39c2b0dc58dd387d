// BagScanSource: scans and odometry from a ROS bag, with tf, with only an Odometry topic, and
// the clear errors for bags it cannot use. Bags are derived from test/data/csail_200.bag.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>

#include "mrslam/ros/bag_source.h"

using namespace mrslam;

namespace {
const std::string kBag = MRSLAM_SOURCE_DIR "/test/data/csail_200.bag";

// Copies kBag to @p out, keeping the messages for which @p keep(topic) is true; if
// @p duplicate_scan_as is not empty, every LaserScan is also written on that topic.
void copyBag(const std::string& out, const std::function<bool(const std::string&)>& keep,
             const std::string& duplicate_scan_as = "") {
  rosbag::Bag in(kBag, rosbag::bagmode::Read), o(out, rosbag::bagmode::Write);
  for (const rosbag::MessageInstance& m : rosbag::View(in)) {
    if (!keep(m.getTopic())) continue;
    o.write(m.getTopic(), m.getTime(), m, m.getConnectionHeader());
    if (!duplicate_scan_as.empty() && m.getDataType() == "sensor_msgs/LaserScan")
      o.write(duplicate_scan_as, m.getTime(), m.instantiate<sensor_msgs::LaserScan>());
  }
}

std::vector<CarmenRecord> readAll(const std::string& path, const BagSourceOptions& o = BagSourceOptions()) {
  BagScanSource src(path, o);
  std::vector<CarmenRecord> out;
  CarmenRecord r;
  while (src.next(&r)) out.push_back(r);
  return out;
}
}  // namespace

TEST(BagSource, ReadsScansWithTfOdometry) {
  EXPECT_TRUE(isRosBag(kBag));
  EXPECT_FALSE(isRosBag(MRSLAM_SOURCE_DIR "/test/data/csail_head80.log"));
  BagScanSource src(kBag, BagSourceOptions());  // odom / base_link match robot_0/odom, robot_0/base_link
  EXPECT_NE(src.description().find("tf robot_0/odom -> robot_0/base_link"), std::string::npos) << src.description();
  std::vector<CarmenRecord> recs;
  CarmenRecord r;
  while (src.next(&r)) recs.push_back(r);
  ASSERT_EQ(recs.size(), 200u);
  EXPECT_EQ(src.skipped(), 0);
  double travel = 0.0;
  for (size_t i = 0; i < recs.size(); ++i) {
    EXPECT_EQ(recs[i].type, CarmenRecord::Type::kLaser);
    EXPECT_EQ(recs[i].scan.ranges.size(), 361u);
    EXPECT_TRUE(recs[i].odom.isFinite());
    if (i) {
      EXPECT_GE(recs[i].stamp, recs[i - 1].stamp);
      travel += std::hypot(recs[i].odom.x - recs[i - 1].odom.x, recs[i].odom.y - recs[i - 1].odom.y);
    }
  }
  EXPECT_GT(travel, 10.0);  // the robot drives through the first rooms of CSAIL
}

TEST(BagSource, FallsBackToTheOdometryTopic) {
  const std::string path = ::testing::TempDir() + "/mrslam_bag_no_tf.bag";
  copyBag(path, [](const std::string& t) { return t != "/tf"; });
  BagScanSource src(path, BagSourceOptions());
  EXPECT_NE(src.description().find("odometry from /robot_0/odom"), std::string::npos) << src.description();
  const auto with_tf = readAll(kBag), with_odom = readAll(path);
  ASSERT_EQ(with_odom.size(), with_tf.size());
  for (size_t i = 0; i < with_tf.size(); ++i) {
    EXPECT_NEAR(with_odom[i].odom.x, with_tf[i].odom.x, 1e-6);
    EXPECT_NEAR(with_odom[i].odom.y, with_tf[i].odom.y, 1e-6);
  }
}

TEST(BagSource, ClearErrorsForBagsItCannotUse) {
  const std::string no_odom = ::testing::TempDir() + "/mrslam_bag_no_odom.bag";
  copyBag(no_odom, [](const std::string& t) { return t != "/tf" && t != "/robot_0/odom"; });
  try {
    BagScanSource src(no_odom, BagSourceOptions());
    FAIL() << "a bag without odometry was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no odometry"), std::string::npos) << e.what();
  }
  const std::string two = ::testing::TempDir() + "/mrslam_bag_two_scans.bag";
  copyBag(two, [](const std::string&) { return true; }, "/robot_0/other_scan");
  try {
    BagScanSource src(two, BagSourceOptions());
    FAIL() << "a bag with two LaserScan topics was accepted without --scan-topic";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--scan-topic"), std::string::npos) << e.what();
  }
  BagSourceOptions o;
  o.scan_topic = "/robot_0/base_scan";
  EXPECT_EQ(readAll(two, o).size(), 200u);
  o.scan_topic = "/nope";
  EXPECT_THROW(BagScanSource(two, o), std::runtime_error);
  EXPECT_THROW(BagScanSource("/nonexistent.bag", BagSourceOptions()), std::runtime_error);
}
