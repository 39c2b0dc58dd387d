// End to end on real data: the first 80 scans of the MIT CSAIL ROBOTLASER1 log
// (test/data/csail_head80.log, a slice of the Freiburg robot-mapping-course csail.log).
#include <gtest/gtest.h>

#include "mrslam/core/carmen_log.h"
#include "mrslam/core/rbpf_slam.h"
#include "mrslam/core/track_monitor.h"

using namespace mrslam;

TEST(RealLog, CsailSliceTracksAndMaps) {
  SlamOptions opt;
  opt.particles = 10;
  RbpfSlam slam(opt);
  CarmenReader reader(MRSLAM_SOURCE_DIR "/test/data/csail_head80.log");
  CarmenRecord rec;
  TrackMonitor monitor;
  int scans = 0, updates = 0;
  double min_ratio = 1.0;
  bool laser_set = false;
  while (reader.next(&rec)) {
    if (rec.type != CarmenRecord::Type::kLaser) continue;
    if (!laser_set) {
      slam.setLaserPose(rec.laser_pose.ominus(rec.odom));
      laser_set = true;
    }
    const ScanResult r = slam.processScan(rec.scan, rec.odom);
    ++scans;
    if (r.status == ScanStatus::kUpdated) {
      ++updates;
      min_ratio = std::min(min_ratio, r.score_ratio);
    }
    monitor.feed(r, opt.particles, nullptr);
  }
  EXPECT_EQ(scans, 80);
  EXPECT_GT(updates, 20);
  EXPECT_FALSE(monitor.lost());
  EXPECT_GT(min_ratio, 0.4);  // every update finds most of its beams in the map
  const OccupancyGrid g = slam.map();
  long occ = 0, free = 0;
  for (int8_t v : g.data) {
    if (v == 100) ++occ;
    if (v == 0) ++free;
  }
  EXPECT_GT(occ, 1000);
  EXPECT_GT(free, 20000);
  EXPECT_EQ(slam.bestTrajectory().size(), static_cast<size_t>(updates + 1));
}
