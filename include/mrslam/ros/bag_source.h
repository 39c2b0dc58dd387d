/**
 * @file bag_source.h
 * @brief Reads laser scans and the odometry at their stamps from a ROS 1 bag, without a roscore.
 *
 * Used by slam_offline: each scan becomes a CarmenRecord (type kLaser) carrying the odometry pose
 * odom_frame -> base_frame at the scan's stamp and the laser pose in the odometry frame, so the
 * offline runner treats a bag exactly like a CARMEN log.
 *
 * Odometry comes from tf (`/tf`, `/tf_static`, interpolated at the scan stamp by tf2::BufferCore);
 * if the bag has no tf path odom_frame -> base_frame, from a nav_msgs/Odometry topic
 * (interpolated between the two messages around the stamp). The laser mounting is
 * base_frame -> the scan's frame_id from tf (identity if the bag has none).
 */
#ifndef MRSLAM_ROS_BAG_SOURCE_H
#define MRSLAM_ROS_BAG_SOURCE_H

#include <memory>
#include <string>
#include <vector>

#include "mrslam/core/carmen_log.h"

namespace mrslam {

/** @brief What to read from the bag; empty strings are detected from the bag's contents. */
struct BagSourceOptions {
  std::string scan_topic;   ///< sensor_msgs/LaserScan topic; empty: the bag's only one
  std::string odom_topic;   ///< nav_msgs/Odometry topic used when tf has no odometry; empty: the only one
  std::string odom_frame = "odom";       ///< also matches "<prefix>/odom"
  std::string base_frame = "base_link";  ///< also matches "<prefix>/base_link"
};

/** @brief A bag opened and indexed; next() streams its scans in time order. */
class BagScanSource {
 public:
  /**
   * @throws std::runtime_error if the bag cannot be read, has no (or several, without
   * @p options.scan_topic) LaserScan topics, or has no odometry (neither tf nor Odometry).
   */
  BagScanSource(const std::string& path, const BagSourceOptions& options);
  ~BagScanSource();

  /** @brief Next scan with its odometry; false at the end. Scans without odometry are counted and skipped. */
  bool next(CarmenRecord* rec);

  /** @brief One line saying which topics and frames are used. */
  const std::string& description() const { return description_; }
  /** @brief LaserScan messages of the scan topic in the bag (for progress output). */
  size_t scanMessages() const;
  /** @brief Scans skipped because no odometry was known at their stamp. */
  long skipped() const { return skipped_; }
  /** @brief Problems found while reading (one message per kind, with a count), for the log. */
  const std::vector<std::string>& notes() const { return notes_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string description_;
  long skipped_ = 0;
  std::vector<std::string> notes_;
};

/** @brief True if @p path starts with the ROS bag magic "#ROSBAG V2.0". */
bool isRosBag(const std::string& path);

}  // namespace mrslam

#endif  // MRSLAM_ROS_BAG_SOURCE_H
