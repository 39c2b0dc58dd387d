#include <gtest/gtest.h>
#include <bzlib.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "mrslam/core/carmen_log.h"

using mrslam::CarmenReader;
using mrslam::CarmenRecord;

namespace {
const char* kLog =
    "# comment\n"
    "PARAM robot_front_laser_max 50.0 nohost 0\n"
    "ODOM 1.5 2.5 0.1 0.2 0.0 0.0 100.5 host 0.1\n"
    "FLASER 3 1.0 2.0 81.91 10.0 20.0 0.5 9.9 19.9 0.5 101.25 host 0.2\n"
    "ROBOTLASER1 0 -1.570796 3.141593 1.570796 80.0 0.01 0 3 1.5 2.5 3.5 0 5.0 6.0 0.2 4.9 6.1 0.2 0 0 0 0 0 102.75 host 0.3\n"
    "FLASER 5 1.0 2.0\n";

void writeGz(const std::string& path, const std::string& text) {
  gzFile f = gzopen(path.c_str(), "wb");
  gzwrite(f, text.data(), static_cast<unsigned>(text.size()));
  gzclose(f);
}

void writeBz2(const std::string& path, const std::string& text) {
  FILE* fp = std::fopen(path.c_str(), "wb");
  int err;
  BZFILE* b = BZ2_bzWriteOpen(&err, fp, 9, 0, 0);
  BZ2_bzWrite(&err, b, const_cast<char*>(text.data()), static_cast<int>(text.size()));
  BZ2_bzWriteClose(&err, b, 0, nullptr, nullptr);
  std::fclose(fp);
}

void checkLog(const std::string& path) {
  CarmenReader r(path);
  CarmenRecord rec;
  ASSERT_TRUE(r.next(&rec));
  EXPECT_EQ(rec.type, CarmenRecord::Type::kOdom);
  EXPECT_DOUBLE_EQ(rec.odom.x, 1.5);
  EXPECT_DOUBLE_EQ(rec.stamp, 100.5);
  EXPECT_DOUBLE_EQ(rec.logger_stamp, 0.1);
  ASSERT_TRUE(r.next(&rec));
  EXPECT_EQ(rec.tag, "FLASER");
  ASSERT_EQ(rec.scan.ranges.size(), 3u);
  EXPECT_FLOAT_EQ(rec.scan.ranges[2], 81.91f);
  EXPECT_DOUBLE_EQ(rec.laser_pose.x, 10.0);
  EXPECT_DOUBLE_EQ(rec.odom.x, 9.9);
  EXPECT_DOUBLE_EQ(rec.stamp, 101.25);
  EXPECT_DOUBLE_EQ(rec.scan.stamp, 101.25);
  EXPECT_DOUBLE_EQ(rec.logger_stamp, 0.2);
  EXPECT_NEAR(rec.scan.angle_min, -M_PI / 2, 1e-12);
  ASSERT_TRUE(r.next(&rec));
  EXPECT_EQ(rec.tag, "ROBOTLASER1");
  ASSERT_EQ(rec.scan.ranges.size(), 3u);
  EXPECT_FLOAT_EQ(rec.scan.ranges[1], 2.5f);
  EXPECT_NEAR(rec.scan.angle_increment, M_PI / 2, 1e-6);
  EXPECT_DOUBLE_EQ(rec.scan.range_max, 80.0);
  EXPECT_DOUBLE_EQ(rec.laser_pose.x, 5.0);
  EXPECT_DOUBLE_EQ(rec.odom.y, 6.1);
  EXPECT_DOUBLE_EQ(rec.stamp, 102.75);
  EXPECT_DOUBLE_EQ(rec.logger_stamp, 0.3);
  EXPECT_FALSE(r.next(&rec));
  EXPECT_EQ(r.malformed(), 1);  // the truncated FLASER
  EXPECT_EQ(r.skipped(), 1);    // PARAM
}
}  // namespace

TEST(CarmenLog, Plain) {
  const std::string p = ::testing::TempDir() + "/mrslam_carmen_test.log";
  std::ofstream(p) << kLog;
  checkLog(p);
  std::remove(p.c_str());
}

TEST(CarmenLog, Gzip) {
  const std::string p = ::testing::TempDir() + "/mrslam_carmen_test.log.gz";
  writeGz(p, kLog);
  checkLog(p);
  std::remove(p.c_str());
}

TEST(CarmenLog, Bzip2) {
  const std::string p = ::testing::TempDir() + "/mrslam_carmen_test.log.bz2";
  writeBz2(p, kLog);
  checkLog(p);
  std::remove(p.c_str());
}

TEST(CarmenLog, FlaserGeometry) {
  double a, inc;
  CarmenReader::flaserGeometry(180, &a, &inc);
  EXPECT_NEAR(inc, M_PI / 180, 1e-12);
  CarmenReader::flaserGeometry(361, &a, &inc);
  EXPECT_NEAR(inc, M_PI / 360, 1e-12);
  EXPECT_NEAR(a, -M_PI / 2, 1e-12);
}

TEST(CarmenLog, LinesWithoutLoggerStampHaveNone) {
  const std::string p = ::testing::TempDir() + "/mrslam_carmen_nologger.log";
  std::ofstream(p) << "ODOM 1.5 2.5 0.1 0.2 0.0 0.0 100.5\n"
                      "FLASER 3 1.0 2.0 3.0 10.0 20.0 0.5 9.9 19.9 0.5 101.25 host notanumber\n";
  CarmenReader r(p);
  CarmenRecord rec;
  ASSERT_TRUE(r.next(&rec));
  EXPECT_TRUE(std::isnan(rec.logger_stamp));
  ASSERT_TRUE(r.next(&rec));
  EXPECT_TRUE(std::isnan(rec.logger_stamp));
  EXPECT_DOUBLE_EQ(rec.stamp, 101.25);
  std::remove(p.c_str());
}

TEST(CarmenLog, MissingFileThrows) { EXPECT_THROW(CarmenReader("/nonexistent/x.log"), std::runtime_error); }
