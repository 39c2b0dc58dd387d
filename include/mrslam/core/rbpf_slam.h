/**
 * @file rbpf_slam.h
 * @brief The gmapping-equivalent Rao-Blackwellized particle filter (Grisetti et al. 2007).
 */
#ifndef MRSLAM_CORE_RBPF_SLAM_H
#define MRSLAM_CORE_RBPF_SLAM_H

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "mrslam/core/grid_map.h"
#include "mrslam/core/motion_model.h"
#include "mrslam/core/odometry_calibration.h"
#include "mrslam/core/options.h"
#include "mrslam/core/scan_matcher.h"
#include "mrslam/core/thread_pool.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief Node of the shared trajectory tree: a particle's pose at one processed scan. */
struct TrajectoryNode {
  Pose2 pose;            ///< corrected robot pose in the map frame
  double stamp = 0.0;    ///< scan time [s]
  uint64_t seq = 0;      ///< index of the scan among all processScan() calls
  std::shared_ptr<TrajectoryNode> parent;
  /** Unlinks the chain iteratively: a long unshared history must not recurse in destructors. */
  ~TrajectoryNode();
};

/** @brief One particle: pose, log weights, own (structure-sharing) map and history. */
struct Particle {
  Pose2 pose;
  double weight = 0.0;      ///< log weight accumulated since the last resampling
  double weight_sum = 0.0;  ///< log weight accumulated since the start (selects the best particle)
  double last_score = 0.0;  ///< scan-matching score at the last update
  GridMap map;
  std::shared_ptr<TrajectoryNode> node;
  explicit Particle(const GridMap& m) : map(m) {}
};

/** @brief What processScan() did with a scan. */
enum class ScanStatus {
  kInitialized,         ///< first scan: maps initialised at the odometry pose
  kUpdated,             ///< motion + scan matching + weights (+ resampling) + map update
  kMotionOnly,          ///< motion applied; travel below linearUpdate/angularUpdate/temporalUpdate
  kNoValidBeams,        ///< motion applied, but no usable beam: no update
  kRejectedEmpty,       ///< zero-length scan: ignored entirely
  kRejectedTimeBackwards,  ///< stamp older than the previous scan: ignored entirely
  kRejectedBadOdometry,    ///< odometry pose not finite: ignored entirely
  kRejectedBadGeometry,    ///< angle_min / angle_increment not finite: ignored entirely
};

/** @brief Short name of a status, for logs. */
const char* toString(ScanStatus s);

/** @brief Outcome of one processScan() call. */
struct ScanResult {
  ScanStatus status = ScanStatus::kRejectedEmpty;
  BeamStats beams;
  bool resampled = false;
  double neff = 0.0;          ///< effective sample size after the update (N when not updated)
  double best_score = 0.0;    ///< match score of the best particle
  double score_ratio = 0.0;   ///< best_score / matching beams, in [0, 1]: 1 = every beam fits
  int matching_beams = 0;
  int supported_hits = 0;      ///< best particle: hit beams ending on a known obstacle (ScanMatcher::consistency)
  int conflicting_hits = 0;    ///< best particle: hit beams ending in well-observed free space
  int crossing_beams = 0;      ///< best particle: beams passing through a confident obstacle
  int wide_search_moved = 0;   ///< particles moved by the wide search (SlamOptions::wide_search)
  /** @brief Beams that updated the map: hits and free-only ones. */
  int usedBeams() const { return beams.hits + beams.free_only; }
  /** @brief crossing_beams / usedBeams(), 0 when none. */
  double crossingShare() const { return usedBeams() ? static_cast<double>(crossing_beams) / usedBeams() : 0.0; }
  /** @brief conflicting / (supported + conflicting), 0 when neither: 1 = the scan contradicts the map. */
  double conflictRatio() const {
    const int k = supported_hits + conflicting_hits;
    return k ? static_cast<double>(conflicting_hits) / k : 0.0;
  }
};

enum class LogLevel { kDebug, kInfo, kWarn, kError };

/**
 * @brief The RBPF. Feed it scans with the odometry pose at their time; read the best pose,
 * map and trajectory. Never throws on bad data: bad scans are reported in the ScanResult and
 * through the log callback.
 */
class RbpfSlam {
 public:
  using LogCallback = std::function<void(LogLevel, const std::string&)>;

  /** An odometry step longer than this [m] between two scans is an odometry reset: not applied. */
  static constexpr double kOdometryResetJump = 50.0;
  /** The wide search's pose is kept only where it scores this many times the hill climb's. */
  static constexpr double kWideSearchGain = 1.5;
  /** ... and only where it fits at least this share of the beams (score ratio; TrackMonitor calls a
   * score ratio below 0.5 low): a scan that mostly sees unmapped space matches poorly everywhere, and
   * the few beams on mapped walls can fit a wrong pose better than the right one. */
  static constexpr double kWideSearchMinRatio = 0.5;
  /** ... and only where no distinct place scores more than this share of its score: a scan that
   * fits two places (a corridor, a row of like rooms) says nothing about which one it is. */
  static constexpr double kWideSearchMaxRunnerUp = 0.8;

  /** @throws std::invalid_argument if options.validate() reports a problem. */
  explicit RbpfSlam(const SlamOptions& options);

  /** @brief Sink for warnings about bad input (default: none). Called from the caller's thread. */
  void setLogCallback(LogCallback cb) { log_ = std::move(cb); }

  /** @brief Laser mounting in the robot base frame (default identity). */
  void setLaserPose(const Pose2& base_to_laser) { laser_pose_ = base_to_laser; }

  /**
   * @brief Processes one scan.
   * @param scan the laser scan (its stamp is used for temporalUpdate and ordering)
   * @param odom the robot's odometry pose at scan.stamp
   */
  ScanResult processScan(const LaserScan& scan, const Pose2& odom);

  bool initialized() const { return initialized_; }
  const SlamOptions& options() const { return opt_; }
  const std::vector<Particle>& particles() const { return particles_; }
  /** @brief Normalised weights of the last update (uniform after resampling or at start). */
  const std::vector<double>& weights() const { return weights_; }
  /** @brief Index of the particle with the highest cumulative log weight (GMapping's choice). */
  int bestParticleIndex() const;
  /** @brief Pose of the best particle at the last scan. */
  Pose2 bestPose() const;
  /**
   * @brief map -> odom transform from the best particle: bestPose() ⊕ odom_at_last_scan^-1; with
   * calibrate_odometry (and not calibrate_motion), the best particle's pose at its last update
   * moved on by the calibrated odometry since then, instead of bestPose().
   */
  Pose2 mapToOdom() const;
  /** @brief Shannon entropy of the normalised weights [nats]. */
  double weightEntropy() const;
  double lastNeff() const { return last_neff_; }
  uint64_t updates() const { return updates_; }
  uint64_t resamplings() const { return resamplings_; }
  /** @brief The odometry's learnt systematic error (options.calibrate_odometry; unused otherwise). */
  const OdometryCalibration& odometryCalibration() const { return calib_; }

  /** @brief Occupancy grid of the best particle's map (occ_thresh from the options). */
  OccupancyGrid map() const;

  /** @brief Best particle's history, oldest first: one node per processed scan. */
  std::vector<TrajectoryNode> bestTrajectory() const;

 private:
  void log(LogLevel level, const std::string& msg) const;
  void normalizeWeights();
  /**
   * @brief When even the best-matching particle fits its scan poorly (score ratio below
   * wide_search_ratio): ScanMatcher::wideSearch() around that particle's odometry guess and, if it
   * finds a score kWideSearchGain times higher, with a score ratio of at least kWideSearchMinRatio
   * and no distinct place above kWideSearchMaxRunnerUp of it,
   * the same correction offered to every particle as a second start of its hill climb, kept where it
   * scores kWideSearchGain times higher than the first and reaches kWideSearchMinRatio.
   * @param[in,out] matched the particles' matched poses (their scores in Particle::last_score)
   * @return the number of particles moved
   */
  int wideSearch(const PreparedScan& ps, std::vector<Pose2>* matched);
  void resample(uint64_t step);

  SlamOptions opt_;
  MotionModel motion_;
  ScanMatcher matcher_;
  ThreadPool pool_;
  LogCallback log_;
  Pose2 laser_pose_;

  std::vector<Particle> particles_;
  std::vector<double> weights_;
  bool initialized_ = false;
  bool have_stamp_ = false;
  double last_stamp_ = 0.0;
  double last_update_stamp_ = 0.0;
  Pose2 last_odom_;
  double linear_distance_ = 0.0, angular_distance_ = 0.0;
  size_t last_beam_count_ = 0;
  uint64_t seq_ = 0;
  uint64_t updates_ = 0, resamplings_ = 0;
  double last_neff_ = 0.0;
  // Odometry prior of the improved proposal: odometry since the last update (the same for every
  // particle, in the frame of its pose at that update) and the motion model's covariance of it.
  Pose2 prior_rel_;
  Eigen::Matrix3d prior_cov_ = Eigen::Matrix3d::Zero();
  // Odometry calibration: the odometry at the last update, and whether a reset broke the stretch.
  OdometryCalibration calib_;
  Pose2 last_update_odom_;
  bool odom_reset_since_update_ = false;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_RBPF_SLAM_H
