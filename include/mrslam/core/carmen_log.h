/**
 * @file carmen_log.h
 * @brief Reader of CARMEN text logs (FLASER, ROBOTLASER1, ODOM), plain, .gz or .bz2.
 *
 * Part of the separate `mrslam_carmen` library (it needs zlib and libbz2); mrslam_core itself
 * depends on Eigen only.
 */
#ifndef MRSLAM_CORE_CARMEN_LOG_H
#define MRSLAM_CORE_CARMEN_LOG_H

#include <memory>
#include <limits>
#include <string>

#include "mrslam/core/scan_matcher.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief One useful log line. */
struct CarmenRecord {
  enum class Type { kLaser, kOdom };
  Type type = Type::kOdom;
  double stamp = 0.0;  ///< ipc_timestamp [s]
  /// logger_timestamp [s] (the last field: the logging machine's clock, relative to the log's
  /// start); NaN if the line has none
  double logger_stamp = std::numeric_limits<double>::quiet_NaN();
  Pose2 odom;          ///< robot odometry pose
  Pose2 laser_pose;    ///< laser pose in the odometry frame (laser records only)
  LaserScan scan;      ///< laser records only; scan.stamp == stamp
  std::string tag;     ///< FLASER, ROBOTLASER1 or ODOM
};

/** @brief Line source that transparently decompresses .gz / .bz2 (chosen by magic bytes). */
class LineReader {
 public:
  virtual ~LineReader() = default;
  /** @return false at end of file. @throws std::runtime_error on a decompression error. */
  virtual bool getLine(std::string* line) = 0;
  /** @throws std::runtime_error if the file cannot be opened. */
  static std::unique_ptr<LineReader> open(const std::string& path);
};

/** @brief Streams CarmenRecords; unknown message types and comments are skipped and counted. */
class CarmenReader {
 public:
  /** @throws std::runtime_error if the file cannot be opened. */
  explicit CarmenReader(const std::string& path);

  /** @brief Next laser or odometry record; false at end of file. Malformed lines are counted and skipped. */
  bool next(CarmenRecord* rec);

  long lines() const { return lines_; }
  long malformed() const { return malformed_; }
  long skipped() const { return skipped_; }

  /** @brief Parses one line; false if it is not a well-formed FLASER/ROBOTLASER1/ODOM line. */
  static bool parseLine(const std::string& line, CarmenRecord* rec, bool* known_type);

  /**
   * @brief Beam geometry CARMEN leaves implicit in FLASER: 180/181 beams -> 1 deg, 360/361 ->
   * 0.5 deg, 540/541 -> 1/3 deg, from -90 deg; otherwise a 180 deg field of view.
   */
  static void flaserGeometry(int beams, double* angle_min, double* angle_increment);

 private:
  std::unique_ptr<LineReader> in_;
  long lines_ = 0, malformed_ = 0, skipped_ = 0;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_CARMEN_LOG_H
