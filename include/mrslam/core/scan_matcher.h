/**
 * @file scan_matcher.h
 * @brief Laser scans and GMapping's likelihood-field scan matcher.
 */
#ifndef MRSLAM_CORE_SCAN_MATCHER_H
#define MRSLAM_CORE_SCAN_MATCHER_H

#include <vector>

#include "mrslam/core/grid_map.h"
#include "mrslam/core/options.h"
#include "mrslam/core/thread_pool.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief One planar laser scan, as sensor_msgs/LaserScan (REP 117 special values allowed). */
struct LaserScan {
  double stamp = 0.0;            ///< acquisition time [s]
  double angle_min = 0.0;        ///< angle of the first beam in the laser frame [rad]
  double angle_increment = 0.0;  ///< angle between beams [rad] (may be negative: upside-down laser)
  double range_min = 0.0;        ///< readings below this are invalid [m]
  double range_max = 0.0;        ///< sensor maximum [m]; <= 0 or inf: unknown
  std::vector<float> ranges;     ///< [m]; NaN invalid, +inf no return, -inf too close
};

/** @brief A beam prepared for matching and mapping, in the laser frame. */
struct PreparedBeam {
  double ex, ey;  ///< end point (range cut at maxUrange) [m]
  double fx, fy;  ///< point one free step (sqrt(2) cells) back from the end point [m]
  bool hit;       ///< the end point is an obstacle (range < maxUrange)
};

/** @brief Counts of how the beams of a scan were classified. */
struct BeamStats {
  int total = 0;      ///< beams in the scan
  int hits = 0;       ///< finite returns below maxUrange (obstacles)
  int free_only = 0;  ///< used for free space only: +inf or beyond maxUrange (cut)
  int nan = 0;        ///< NaN: skipped
  int too_close = 0;  ///< -inf, zero or below range_min: skipped
  int too_far = 0;    ///< finite but beyond maxRange: skipped
};

/** @brief A scan turned into beams of known geometry; built by ScanMatcher::prepare(). */
struct PreparedScan {
  Pose2 laser;                       ///< laser pose in the robot base frame
  std::vector<PreparedBeam> beams;   ///< every beam that updates the map
  std::vector<int> match;            ///< indices into beams used for matching (hits, lskip)
  BeamStats stats;
};

/** @brief GMapping's ScanMatcher: score, likelihood, hill-climbing optimiser, map update. */
class ScanMatcher {
 public:
  /** Cells whose hit ratio exceeds this count as obstacles when scoring (GMapping: 0.1). */
  static constexpr double kFullnessThreshold = 0.1;
  /** Log-likelihood of a beam with no obstacle in its window, before dividing by lsigma. */
  static constexpr double kNullLikelihood = -0.5;
  /** Most Gauss-Newton steps after the hill climb (it converges in 2-3 on real scans). */
  static constexpr int kRefinementIterations = 5;

  explicit ScanMatcher(const SlamOptions& options);

  /**
   * @brief Classifies the beams of @p scan (see BeamStats) and precomputes their geometry.
   *
   * Range rules (REP 117 + GMapping): NaN skipped; -inf, 0 and r < range_min skipped;
   * +inf is "no return": free space up to maxUrange, never a hit; a finite r > maxRange is
   * skipped (maxRange unset: the scan's range_max if known, else no limit); maxUrange < r <= maxRange
   * clears free space up to maxUrange; other beams are hits.
   */
  PreparedScan prepare(const LaserScan& scan, const Pose2& laser_in_base) const;

  /** @brief GMapping score: sum over matching beams of exp(-d^2 / sigma). */
  double score(const GridMap& map, const Pose2& pose, const PreparedScan& scan) const;

  /**
   * @brief Score and log-likelihood (sum of -d^2/lsigma, or kNullLikelihood/lsigma on no match).
   * @param score may be nullptr when only the likelihood is needed (skips the exp per beam)
   */
  void likelihoodAndScore(const GridMap& map, const Pose2& pose, const PreparedScan& scan, double* loglik,
                          double* score) const;

  /**
   * @brief GMapping's hill climber: moves +-lstep in x and y, +-astep in theta, halving the steps
   * when no move improves, until `iterations` halvings were done; then (options.match_refinement)
   * Gauss-Newton steps on the same score, kept while they improve it.
   * @param[out] best best pose found
   * @return best score
   */
  double optimize(const GridMap& map, const Pose2& init, const PreparedScan& scan, Pose2* best) const;

  /**
   * @brief A wide search for a scan that the hill climber could not place: score() on a grid of
   * poses around @p init (positions within +-linear_range in steps of two cells, headings within
   * +-angle_range in steps of kWideAngleStep), then optimize() from @p init and from the
   * kWideStarts best grid poses that are distinct places (kWideDistinctM / kWideDistinctRad apart).
   * The grid step of two cells keeps every position within a cell of a grid pose (per axis),
   * inside the endpoint window of kernelSize >= 1 (the grid uses at least 1); its heading step
   * moves a beam 5 m long by 0.1 m. The grid scores at most kWideGridBeams beams, evenly spread,
   * the hill climbs all of them. A window below one step leaves only the odometry guess. Costs about (2 linear_range / 2 delta + 1)^2 (2 angle_range /
   * kWideAngleStep + 1) evaluations of kWideGridBeams beams: for rare scans only (see
   * SlamOptions::wide_search).
   * @param[out] best best pose found
   * @param[out] runner_up if not null: the best score of a climb that ended at a distinct place,
   *   divided by the best score (0..1; near 1: the scan fits two places, as along a corridor)
   * @param pool if not null: the grid's headings and the climbs run on it (the same result)
   * @return the best pose's score
   */
  double wideSearch(const GridMap& map, const Pose2& init, const PreparedScan& scan, double linear_range,
                    double angle_range, Pose2* best, double* runner_up = nullptr, ThreadPool* pool = nullptr) const;
  /** Heading step of wideSearch()'s grid [rad]: a beam 5 m long moves by 0.1 m. */
  static constexpr double kWideAngleStep = 0.02;
  /** Distinct places of wideSearch() refined by the hill climber. */
  static constexpr int kWideStarts = 6;
  /** Two poses of wideSearch() are distinct places when this far apart [m] or turned ... */
  static constexpr double kWideDistinctM = 0.3;
  /** ... this much [rad]. */
  static constexpr double kWideDistinctRad = 0.1;
  /** Most beams wideSearch() scores on its grid (evenly spread over the matching beams). */
  static constexpr int kWideGridBeams = 90;

  /** @brief Ray-traces every beam of @p scan from robot pose @p pose into @p map. */
  void registerScan(GridMap* map, const Pose2& pose, const PreparedScan& scan) const;

  /** A cell seen at least this often and never (or almost never) hit is well-observed free space. */
  static constexpr int kConflictMinVisits = 3;

  /**
   * @brief How the obstacles of @p scan at @p pose agree with what @p map already knows.
   *
   * For every hit beam, the end point is *supported* when a cell of the 3x3 block around it is
   * an obstacle (hit ratio > kFullnessThreshold), and *in conflict* when the whole block is
   * known free: each cell observed and not an obstacle, the end cell itself observed at least
   * kConflictMinVisits times. Other end points fall in unexplored space. A filter that keeps
   * track sees few conflicts (moving people, glass); a map that did not close a loop sees many
   * when the robot returns to a place it mapped elsewhere: its walls land in old free space.
   * With @p crossing, also the beams (hits and free-only) that pass through a confident obstacle
   * (hit at least kConflictMinVisits times, hit ratio > 0.5) more than 3 cells before their end:
   * walls of the map that the laser now sees through.
   * Call before registerScan() adds the scan itself. Read-only; costs one ray walk per beam.
   */
  void consistency(const GridMap& map, const Pose2& pose, const PreparedScan& scan, int* supported,
                   int* conflicting, int* crossing = nullptr) const;

 private:
  /** One Gauss-Newton step on score() from @p pose; false if too few beams find an obstacle. */
  bool gaussNewtonStep(const GridMap& map, const Pose2& pose, const PreparedScan& scan, Pose2* out) const;

  template <bool kWithLikelihood>
  void evaluate(const GridMap& map, const Pose2& pose, const PreparedScan& scan, double* loglik,
                double* score) const;

  SlamOptions opt_;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_SCAN_MATCHER_H
