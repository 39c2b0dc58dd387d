/**
 * @file track_monitor.h
 * @brief Detects a filter that lost track (sustained low match scores, collapsed Neff, depletion)
 *        and scans that contradict the map (MapConflictMonitor).
 */
#ifndef MRSLAM_CORE_TRACK_MONITOR_H
#define MRSLAM_CORE_TRACK_MONITOR_H

#include <cstdint>
#include <cstdio>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include "mrslam/core/rbpf_slam.h"

namespace mrslam {

/** @brief One lost-track episode: from the update that raised it to the first good one after. */
struct LostTrackEpisode {
  uint64_t start_scan = 0;   ///< index (among the fed results) of the update that raised the flag
  uint64_t end_scan = 0;     ///< index of the first update that was good again; == start while open
  double start_stamp = 0.0;  ///< stamps of those scans [s]
  double end_stamp = 0.0;
  bool open = true;          ///< not recovered by the end of the run
  std::string reason;
};

/** @brief Mean of the last @p n values fed (a sliding window). */
class WindowMean {
 public:
  explicit WindowMean(int n) : n_(n) {}
  void add(double v) {
    values_.push_back(v);
    sum_ += v;
    if (static_cast<int>(values_.size()) > n_) {
      sum_ -= values_.front();
      values_.pop_front();
    }
  }
  /** @brief The window holds @p n values (never, for n <= 0). */
  bool full() const { return n_ > 0 && static_cast<int>(values_.size()) == n_; }
  double mean() const { return values_.empty() ? 0.0 : sum_ / values_.size(); }

 private:
  int n_;
  std::deque<double> values_;
  double sum_ = 0.0;
};

/**
 * @brief Episodes of a condition checked at every update: one opens at the first update where
 * the condition holds and closes at the first where it no longer does.
 */
class EpisodeLog {
 public:
  /**
   * @param holds the condition at this update; @p index, @p stamp the update's scan index and time
   * @param reason called only when an episode opens, for its text
   * @return true when this update opens an episode
   */
  template <class ReasonFn>
  bool update(bool holds, uint64_t index, double stamp, ReasonFn reason) {
    if (open_ && !holds) {
      episodes_.back().open = false;
      episodes_.back().end_scan = index;
      episodes_.back().end_stamp = stamp;
      closed_at_ = index;
    }
    const bool starts = holds && !open_;
    open_ = holds;
    if (starts) {
      LostTrackEpisode e;
      e.start_scan = e.end_scan = index;
      e.start_stamp = e.end_stamp = stamp;
      e.reason = reason();
      episodes_.push_back(std::move(e));
    }
    return starts;
  }
  /** @brief An episode closed at update @p index. */
  bool closedAt(uint64_t index) const { return !open_ && !episodes_.empty() && closed_at_ == index; }
  const std::vector<LostTrackEpisode>& intervals() const { return episodes_; }

 private:
  bool open_ = false;
  uint64_t closed_at_ = 0;
  std::vector<LostTrackEpisode> episodes_;
};

/**
 * @brief Watches ScanResults of filter updates and raises a flag with a reason.
 *
 * An episode starts when
 * - the scan-match score ratio of the best particle stayed below min_score_ratio for
 *   low_score_updates consecutive updates (the scans no longer fit the map: wrong odometry, a
 *   changed or unmappable scene), or
 * - Neff stayed below min_neff_ratio x N for low_neff_updates consecutive updates (the weights
 *   collapse onto one particle at every update), or
 * - the mean of Neff / N over the last depletion_window updates fell below
 *   min_mean_neff_ratio (particle depletion: the weights degenerate at most updates, and the
 *   resampling after each such update hides it from the consecutive test; Neff is taken before
 *   resampling); it lasts until that mean is back above recover_mean_neff_ratio, so a mean
 *   hovering at the threshold is one episode, not many.
 * It ends at the first update for which none of them holds any more.
 */
class TrackMonitor {
 public:
  /**
   * @param min_score_ratio a score ratio (best score / matching beams) below this is "low":
   *        fewer than about half of the beams find their obstacle in the map
   * @param low_score_updates this many consecutive low updates means lost track
   * @param min_neff_ratio Neff / particles below this is "collapsed"
   * @param low_neff_updates this many consecutive collapsed updates means particle depletion
   * @param min_mean_neff_ratio mean Neff / particles over the window below this is depletion
   * @param depletion_window updates in that window (the test waits until it is full)
   * @param recover_mean_neff_ratio a depletion lasts until the window mean is back above this
   */
  explicit TrackMonitor(double min_score_ratio = 0.5, int low_score_updates = 10, double min_neff_ratio = 0.1,
                        int low_neff_updates = 5, double min_mean_neff_ratio = 0.35, int depletion_window = 20,
                        double recover_mean_neff_ratio = 0.5)
      : min_score_ratio_(min_score_ratio),
        low_score_updates_(low_score_updates),
        min_neff_ratio_(min_neff_ratio),
        low_neff_updates_(low_neff_updates),
        min_mean_neff_ratio_(min_mean_neff_ratio),
        depletion_window_(depletion_window),
        recover_mean_neff_ratio_(recover_mean_neff_ratio),
        neff_window_(depletion_window) {}

  /**
   * @brief Feeds one result; only kUpdated results count.
   * @return true when this result starts a lost-track episode (log it once), with @p reason set.
   */
  bool feed(const ScanResult& r, int particles, std::string* reason, double stamp = 0.0) {
    const uint64_t index = fed_++;
    if (r.status != ScanStatus::kUpdated) return false;
    low_score_ = r.score_ratio < min_score_ratio_ ? low_score_ + 1 : 0;
    low_neff_ = r.neff < min_neff_ratio_ * particles ? low_neff_ + 1 : 0;
    neff_window_.add(particles > 0 ? r.neff / particles : 0.0);
    const double mean_ratio = neff_window_.full() ? neff_window_.mean() : 1.0;
    // with hysteresis: once depleted, until the mean is back at recover_mean_neff_ratio
    depleted_ = neff_window_.full() &&
                (mean_ratio < min_mean_neff_ratio_ || (depleted_ && mean_ratio < recover_mean_neff_ratio_));
    const bool now = low_score_ >= low_score_updates_ || low_neff_ >= low_neff_updates_ || depleted_;
    const bool starts = log_.update(now, index, stamp, [&] {
      char buf[200];
      if (low_score_ >= low_score_updates_)
        std::snprintf(buf, sizeof(buf), "scan match scores stayed low (score ratio < %.2f) for %d updates",
                      min_score_ratio_, low_score_);
      else if (low_neff_ >= low_neff_updates_)
        std::snprintf(buf, sizeof(buf), "effective sample size collapsed (Neff < %.2f N) for %d updates",
                      min_neff_ratio_, low_neff_);
      else
        std::snprintf(buf, sizeof(buf),
                      "particle depletion: mean effective sample size %.2f N (< %.2f N) over the last %d updates",
                      mean_ratio, min_mean_neff_ratio_, depletion_window_);
      return std::string(buf);
    });
    if (starts && reason) *reason = log_.intervals().back().reason;
    return starts;
  }

  /** @brief True when an update ends an episode (call after feed(); for a "recovered" log line). */
  bool justRecovered() const { return fed_ > 0 && log_.closedAt(fed_ - 1); }

  bool lost() const { return !log_.intervals().empty(); }
  int episodes() const { return static_cast<int>(log_.intervals().size()); }
  const std::vector<LostTrackEpisode>& intervals() const { return log_.intervals(); }

 private:
  double min_score_ratio_;
  int low_score_updates_;
  double min_neff_ratio_;
  int low_neff_updates_;
  double min_mean_neff_ratio_;
  int depletion_window_;
  double recover_mean_neff_ratio_;
  WindowMean neff_window_;  // Neff / N of the last depletion_window_ updates
  bool depleted_ = false;
  int low_score_ = 0, low_neff_ = 0;
  uint64_t fed_ = 0;
  EpisodeLog log_;
};

/**
 * @brief Watches the best particle's scans for contradictions with its own map: a warning, not
 * lost track.
 *
 * An episode starts when, averaged over the last @p window updates, more than
 * @p max_crossing_share of the scan's beams pass through confident obstacles of the best
 * particle's map (ScanResult::crossing_beams): the robot came back to a place its map holds
 * elsewhere, i.e. a loop being closed with a large error. It ends when that mean is below the
 * threshold again. The filter often recovers (the loop snaps into place), so this is reported
 * as "check the map here", and does not set lost track.
 */
class MapConflictMonitor {
 public:
  explicit MapConflictMonitor(double max_crossing_share = 0.25, int window = 3)
      : max_crossing_share_(max_crossing_share), window_(window), recent_(window) {}

  /**
   * @brief Feeds one result; only kUpdated results count.
   * @return true when this result starts an episode (log it once), with @p message set.
   */
  bool feed(const ScanResult& r, std::string* message, double stamp = 0.0) {
    const uint64_t index = fed_++;
    if (r.status != ScanStatus::kUpdated) return false;
    recent_.add(r.crossingShare());
    const double mean = recent_.mean();
    const bool starts = log_.update(recent_.full() && mean > max_crossing_share_, index, stamp, [&] {
      char buf[200];
      std::snprintf(buf, sizeof(buf),
                    "%.0f %% of the beams passed through walls of the map over the last %d updates: a loop closed "
                    "with a large error? check the map there",
                    100.0 * mean, window_);
      return std::string(buf);
    });
    if (starts && message) *message = log_.intervals().back().reason;
    return starts;
  }

  int episodes() const { return static_cast<int>(log_.intervals().size()); }
  const std::vector<LostTrackEpisode>& intervals() const { return log_.intervals(); }

 private:
  double max_crossing_share_;
  int window_;
  WindowMean recent_;
  uint64_t fed_ = 0;
  EpisodeLog log_;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_TRACK_MONITOR_H
