/**
 * @file odometry_source.h
 * @brief Which of a log's odometry readings places the scans between filter updates best.
 */
#ifndef MRSLAM_CORE_ODOMETRY_SOURCE_H
#define MRSLAM_CORE_ODOMETRY_SOURCE_H

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "mrslam/core/odometry_calibration.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief One odometry reading with its time stamp. */
struct OdomSample {
  double stamp = 0.0;
  Pose2 pose;
};

/** @brief Sorts readings by stamp, keeping the order of equal stamps. */
void sortByStamp(std::vector<OdomSample>* samples);

/**
 * @brief Odometry at time @p t: interpolated between the two neighbouring samples (the increment
 * from the earlier one scaled by the time fraction, so position linearly and heading along the
 * shorter turn), or the first / last sample when @p t is at most @p max_hold outside them.
 * @param samples readings in time order (sortByStamp)
 * @return false (and @p p untouched) if there is no sample or @p t is further outside
 */
bool odometryAt(const std::vector<OdomSample>& samples, double t, double max_hold, Pose2* p);

/**
 * @brief odometryAt() at each of @p stamps shifted by @p latency, held at the first / last sample
 * however far outside them.
 * @param samples readings in time order (equal stamps allowed)
 * @return one pose per stamp; all non-finite if @p samples is empty
 */
std::vector<Pose2> interpolateOdometry(const std::vector<OdomSample>& samples, const std::vector<double>& stamps,
                                       double latency);

/**
 * @brief How well an odometry predicts the filter's corrected motion, as the filter would use it.
 *
 * Replays an OdometryCalibration (weight @p prior) over the stretches between consecutive
 * updates. Each stretch's corrected increment is predicted by the calibration learnt before it,
 * and then the stretch is learnt.
 * @param odom odometry pose of every scan
 * @param updates scan indices of the updates, increasing
 * @param corrected corrected pose of each update, by scan index
 * @param[out] after if not null: the calibration after each update, by scan index
 * @return mean of |error xy|^2 + (0.5 m * error theta)^2 over the stretches, each truncated at
 *         (0.3 m)^2 [m^2]; +inf if there is no stretch or a pose is not finite
 */
double predictionError(const std::vector<Pose2>& odom, const std::vector<uint64_t>& updates,
                       const std::unordered_map<uint64_t, Pose2>& corrected, double prior,
                       std::unordered_map<uint64_t, OdometryCalibration>* after = nullptr);

/** @brief What chooseOdometry() decided. */
struct OdometryChoice {
  bool use_samples = false;  ///< false: the scans' own odometry; true: the samples at latency
  double latency = 0.0;      ///< [s] added to the scan stamps before interpolating the samples
  double own_error = 0.0;    ///< predictionError() of the scans' own odometry
  double best_error = 0.0;   ///< predictionError() of the best interpolated candidate (+inf: none)
  double best_latency = 0.0; ///< its latency
  std::vector<Pose2> odom;   ///< with use_samples: the chosen odometry of every scan
  std::unordered_map<uint64_t, OdometryCalibration> calibration;  ///< with use_samples: after each update
};

/**
 * @brief Chooses the odometry for placing the scans between updates.
 *
 * A log can carry two odometry readings: the pose stored with each scan (CARMEN's FLASER /
 * ROBOTLASER1 fields, which the robot software may fill with the last odometry message, one
 * message period stale) and the odometry messages themselves (ODOM lines). The samples are
 * interpolated at the scan stamps plus each latency in [-max_latency, max_latency] (steps of
 * @p step). The result is kept if its predictionError() against the filter's own corrected
 * updates is below @p margin times that of the scans' own odometry, with at least
 * @p min_stretches stretches. No reference is used: only the run's own corrections.
 */
OdometryChoice chooseOdometry(const std::vector<Pose2>& own, const std::vector<OdomSample>& samples,
                              const std::vector<double>& stamps, const std::vector<uint64_t>& updates,
                              const std::unordered_map<uint64_t, Pose2>& corrected, double prior,
                              double max_latency = 0.2, double step = 0.02, double margin = 0.8,
                              int min_stretches = 20);

}  // namespace mrslam

#endif  // MRSLAM_CORE_ODOMETRY_SOURCE_H
