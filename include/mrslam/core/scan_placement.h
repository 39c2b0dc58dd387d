/**
 * @file scan_placement.h
 * @brief Poses of the scans between filter updates, for an offline trajectory of every scan.
 */
#ifndef MRSLAM_CORE_SCAN_PLACEMENT_H
#define MRSLAM_CORE_SCAN_PLACEMENT_H

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "mrslam/core/odometry_calibration.h"
#include "mrslam/core/options.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief How scans between two filter updates are placed. */
enum class Placement {
  kForward,  ///< odometry from the last corrected pose
  kSmooth,   ///< forward and backward odometry estimates blended by their motion-model variance
};

/**
 * @brief Places every scan of a run.
 *
 * Scans whose index is in @p corrected get that pose (the best particle's pose at a filter
 * update). kForward places a scan j between updates a < j < b at corrected[a] ⊕ (odom[a]⁻¹ ⊕ odom[j]).
 * kSmooth also forms the backward estimate corrected[b] ⊕ (odom[b]⁻¹ ⊕ odom[j]) and blends the two
 * with weights inversely proportional to the variance GMapping's motion model (srr, srt, str, stt
 * of @p opt) accumulates between a and j and between j and b: the smoothed estimate of an
 * odometry chain whose two ends are known, computed separately for position and heading. Scans
 * after the last update are placed forward; scans before the first are left in the odometry
 * frame. A scan whose odometry is not finite gets the previous scan's pose.
 *
 * With @p calibration, the increment odom[a]⁻¹ ⊕ odom[j] is first calibrated
 * (OdometryCalibration::apply) by the model in force after the update at a (the one the filter
 * had learnt by then), as one increment, as the model was learnt; for kSmooth the forward
 * increment odom[j]⁻¹ ⊕ odom[b] is calibrated and inverted. Increments longer than 50 m (an
 * odometry reset) are not calibrated.
 *
 * @param odom odometry pose of every scan, in order
 * @param corrected corrected poses by scan index
 * @param calibration if not null: the odometry calibration after each update, by scan index
 * @param[out] sigma_xy, sigma_theta if not null: standard deviation [m], [rad] of each placement
 *             under the motion model (0 at corrected scans and before the first one)
 */
std::vector<Pose2> placeScans(const std::vector<Pose2>& odom, const std::unordered_map<uint64_t, Pose2>& corrected,
                              const SlamOptions& opt, Placement mode, std::vector<double>* sigma_xy = nullptr,
                              std::vector<double>* sigma_theta = nullptr,
                              const std::unordered_map<uint64_t, OdometryCalibration>* calibration = nullptr);

}  // namespace mrslam

#endif  // MRSLAM_CORE_SCAN_PLACEMENT_H
