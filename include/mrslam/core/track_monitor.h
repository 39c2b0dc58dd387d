/**
 * @file track_monitor.h
 * @brief Detects a filter that lost track: sustained low match scores or collapsed Neff.
 */
#ifndef MRSLAM_CORE_TRACK_MONITOR_H
#define MRSLAM_CORE_TRACK_MONITOR_H

#include <string>

#include "mrslam/core/rbpf_slam.h"

namespace mrslam {

/** @brief Watches ScanResults of filter updates and raises a flag with a reason. */
class TrackMonitor {
 public:
  /**
   * @param min_score_ratio a score ratio (best score / matching beams) below this is "low":
   *        fewer than about half of the beams find their obstacle in the map
   * @param low_score_updates this many consecutive low updates means lost track
   * @param min_neff_ratio Neff / particles below this is "collapsed"
   * @param low_neff_updates this many consecutive collapsed updates means particle depletion
   */
  explicit TrackMonitor(double min_score_ratio = 0.5, int low_score_updates = 10, double min_neff_ratio = 0.1,
                        int low_neff_updates = 5)
      : min_score_ratio_(min_score_ratio),
        low_score_updates_(low_score_updates),
        min_neff_ratio_(min_neff_ratio),
        low_neff_updates_(low_neff_updates) {}

  /**
   * @brief Feeds one result; only kUpdated results count.
   * @return true when this result starts a lost-track episode (log it once), with @p reason set.
   */
  bool feed(const ScanResult& r, int particles, std::string* reason) {
    if (r.status != ScanStatus::kUpdated) return false;
    low_score_ = r.score_ratio < min_score_ratio_ ? low_score_ + 1 : 0;
    low_neff_ = r.neff < min_neff_ratio_ * particles ? low_neff_ + 1 : 0;
    const bool now = low_score_ >= low_score_updates_ || low_neff_ >= low_neff_updates_;
    const bool starts = now && !in_episode_;
    in_episode_ = now;
    if (starts) {
      episodes_++;
      if (reason)
        *reason = low_score_ >= low_score_updates_
                      ? "scan match scores stayed low for " + std::to_string(low_score_) + " updates"
                      : "effective sample size collapsed for " + std::to_string(low_neff_) + " updates";
    }
    return starts;
  }

  bool lost() const { return episodes_ > 0; }
  int episodes() const { return episodes_; }

 private:
  double min_score_ratio_;
  int low_score_updates_;
  double min_neff_ratio_;
  int low_neff_updates_;
  int low_score_ = 0, low_neff_ = 0, episodes_ = 0;
  bool in_episode_ = false;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_TRACK_MONITOR_H
