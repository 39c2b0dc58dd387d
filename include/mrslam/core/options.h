/**
 * @file options.h
 * @brief Parameters of the RBPF core, named and defaulted as slam_gmapping's ROS parameters.
 */
#ifndef MRSLAM_CORE_OPTIONS_H
#define MRSLAM_CORE_OPTIONS_H

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace mrslam {

/**
 * @brief All tunables of the filter. Member names are slam_gmapping's parameter names so that
 * existing configs map 1:1 (STYLE.md section 3 exception).
 */
struct SlamOptions {
  int particles = 30;              ///< number of particles
  double delta = 0.05;             ///< map resolution [m/cell]
  double xmin = -100.0;            ///< initial map extent [m], relative to the first pose (the map grows beyond it)
  double ymin = -100.0;            ///< initial map extent [m]
  double xmax = 100.0;             ///< initial map extent [m]
  double ymax = 100.0;             ///< initial map extent [m]
  double maxUrange = 80.0;         ///< usable range: beams are cut here [m]
  double maxRange = -1.0;          ///< beams longer than this are ignored [m]; <= 0: unset (see below)
  double sigma = 0.05;             ///< scan-matcher endpoint sigma (gmapping: exp(-d^2/sigma)) [m^2]
  int kernelSize = 1;              ///< search window around each endpoint [cells]
  double lstep = 0.05;             ///< initial linear hill-climb step [m]
  double astep = 0.05;             ///< initial angular hill-climb step [rad]
  int iterations = 5;              ///< number of step halvings of the hill climb
  double lsigma = 0.075;           ///< likelihood sigma of a beam [m^2]
  double ogain = 3.0;              ///< gain smoothing the likelihood when normalising weights
  int lskip = 0;                   ///< use one beam out of (lskip+1) for matching
  double minimumScore = 0.0;       ///< accept the match only if its score exceeds this
  double srr = 0.1;                ///< odometry error: translation from translation
  double srt = 0.2;                ///< odometry error: rotation from translation
  double str = 0.1;                ///< odometry error: translation from rotation
  double stt = 0.2;                ///< odometry error: rotation from rotation
  double linearUpdate = 1.0;       ///< process a scan after this much travel [m]
  double angularUpdate = 0.5;      ///< process a scan after this much rotation [rad]
  double temporalUpdate = -1.0;    ///< process a scan after this much time [s]; < 0: off
  double resampleThreshold = 0.5;  ///< resample when Neff < resampleThreshold * particles
  double llsamplerange = 0.01;     ///< improved proposal: linear sampling half-range [m]
  double llsamplestep = 0.01;      ///< improved proposal: linear sampling step [m]
  double lasamplerange = 0.005;    ///< improved proposal: angular sampling half-range [rad]
  double lasamplestep = 0.005;     ///< improved proposal: angular sampling step [rad]
  double occ_thresh = 0.25;        ///< occupancy threshold of the output grid
  // mrslam extensions (snake_case: not slam_gmapping parameters).
  /// Improved proposal: true draws the new pose from the Gaussian fitted to the K samples
  /// (Grisetti et al. 2007); false takes the Gaussian's mean (less noise; the default).
  bool sample_proposal = false;
  /// Scan matcher: reject an endpoint cell whose cell one free step back along the beam is
  /// occupied. GMapping has this check but computes the free cell's offset wrongly, so in
  /// practice it never fires there; false (the default) matches GMapping's behaviour.
  bool free_cell_check = false;
  /// Improved proposal: weight the K samples (and the particle weight, eq. 3.3) by the odometry
  /// prior p(x_t | x_{t-1}, u) as well as the likelihood, as in Grisetti et al. 2007, eq. 3.1;
  /// false (the default) uses the likelihood only, as GMapping's code does.
  bool proposal_prior = false;
  /// Scan matcher: after GMapping's hill climb, Gauss-Newton steps on the same score (sub-step
  /// precision: the climber stops at lstep / 2^iterations on a grid of axis moves); false (the
  /// default): the hill climb only, as GMapping.
  bool match_refinement = false;
  /// Improved proposal: the new pose is the scan matcher's optimum (the proposal's mode, what
  /// GMapping's code keeps), the K samples still give the weight (eq. 3.3) and, with
  /// sample_proposal, the spread; false (the default): the likelihood-weighted mean of the K
  /// samples (a +-llsamplerange / +-lasamplerange grid), which a flat likelihood can pull off the
  /// optimum by up to a grid step per update.
  bool proposal_at_match = false;
  /// Scan matcher: when even the best-matching particle's score ratio (score per matching beam,
  /// 1 = every beam fits) is below wide_search_ratio, search positions within +-wide_search_range
  /// and headings within +-wide_search_angle of its odometry guess (ScanMatcher::wideSearch) for a
  /// pose that the hill climber cannot reach (it climbs to the local optimum nearest its start,
  /// a few cells and degrees away): a wheel slip or a turn the odometry missed. Never triggers
  /// on scans that match.
  bool wide_search = true;
  double wide_search_ratio = 0.4;   ///< score ratio below which the wide search runs
  double wide_search_range = 1.0;   ///< [m] half-width of its position window
  double wide_search_angle = 0.8;   ///< [rad] half-width of its heading window
  /// Odometry: learn the odometry's systematic error (turn per metre, scale of travel and of turns)
  /// from the filter's corrections at its updates (OdometryCalibration). slam_offline places the
  /// scans between updates with the calibrated odometry, and mapToOdom() follows it between updates.
  bool calibrate_odometry = true;
  /// ... and also move the particles by the calibrated odometry (off by default: on the robustness
  /// bench it closed six loops worse and four better, on Intel and ACES it changed nothing beyond
  /// the seed-to-seed spread).
  bool calibrate_motion = false;
  /// Weight of the prior that the odometry is right (ridge weight, in the units of the summed
  /// squared increments: m^2 and rad^2; 5 is about ten updates of 0.7 m).
  double odometry_calibration_prior = 5.0;
  static constexpr int kMaxThreads = 64;  ///< the largest `threads` validate() accepts
  int threads = 2;                 ///< worker threads for the per-particle steps (1..kMaxThreads)
  uint64_t seed = 0;               ///< seed of every random draw (runs are reproducible)

  /**
   * @brief Checks ranges and consistency.
   * @return one human-readable message per problem; empty when the options are usable.
   */
  std::vector<std::string> validate() const;

  /**
   * @brief Sets one option from its slam_gmapping name and a textual value.
   * @return false if the key is unknown or the value does not parse.
   */
  bool set(const std::string& key, const std::string& value);
};

/**
 * @brief A boolean option's textual value: true/True/1 or false/False/0.
 * @return false (and @p out untouched) for anything else.
 */
bool parseBool(const std::string& value, bool* out);

/**
 * @brief Reads a flat YAML file of `key: value` scalar lines (comments with '#', blank lines).
 *
 * Handles flat scalar keys only: no nesting, lists, anchors or multi-line values. Keys that are
 * not SlamOptions members are returned in @p unknown (the ROS node's frame names and such).
 * @throws std::runtime_error if the file cannot be opened or a known key has a bad value.
 */
void loadOptionsFile(const std::string& path, SlamOptions* options,
                     std::map<std::string, std::string>* unknown = nullptr);

}  // namespace mrslam

#endif  // MRSLAM_CORE_OPTIONS_H
