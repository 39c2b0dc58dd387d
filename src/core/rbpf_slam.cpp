#include "mrslam/core/rbpf_slam.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "mrslam/core/resampling.h"
#include "mrslam/core/rng.h"

namespace mrslam {

namespace {
// Offsets that keep the random streams of motion, proposal and resampling apart.
constexpr uint64_t kProposalStream = 1ULL << 32;
constexpr uint64_t kResampleStream = 1ULL << 33;

std::string describe(const std::vector<std::string>& errors) {
  std::string s = "invalid SLAM options:";
  for (const auto& e : errors) s += " " + e + ";";
  return s;
}
}  // namespace

TrajectoryNode::~TrajectoryNode() {
  std::shared_ptr<TrajectoryNode> p = std::move(parent);
  while (p && p.use_count() == 1) {
    std::shared_ptr<TrajectoryNode> next = std::move(p->parent);
    p.reset();
    p = std::move(next);
  }
}

const char* toString(ScanStatus s) {
  switch (s) {
    case ScanStatus::kInitialized: return "initialized";
    case ScanStatus::kUpdated: return "updated";
    case ScanStatus::kMotionOnly: return "motion_only";
    case ScanStatus::kNoValidBeams: return "no_valid_beams";
    case ScanStatus::kRejectedEmpty: return "rejected_empty";
    case ScanStatus::kRejectedTimeBackwards: return "rejected_time_backwards";
    case ScanStatus::kRejectedBadOdometry: return "rejected_bad_odometry";
    case ScanStatus::kRejectedBadGeometry: return "rejected_bad_geometry";
  }
  return "unknown";
}

RbpfSlam::RbpfSlam(const SlamOptions& options)
    : opt_(options),
      motion_(options.srr, options.srt, options.str, options.stt),
      matcher_(options),
      pool_(std::max(1, options.threads)),
      calib_(options.odometry_calibration_prior) {
  const auto errors = options.validate();
  if (!errors.empty()) throw std::invalid_argument(describe(errors));
  weights_.assign(opt_.particles, 1.0 / opt_.particles);
  last_neff_ = opt_.particles;
}

void RbpfSlam::log(LogLevel level, const std::string& msg) const {
  if (log_) log_(level, msg);
}

ScanResult RbpfSlam::processScan(const LaserScan& scan, const Pose2& odom) {
  ScanResult r;
  r.neff = last_neff_;
  const uint64_t seq = seq_++;
  if (scan.ranges.empty()) {
    r.status = ScanStatus::kRejectedEmpty;
    log(LogLevel::kWarn, "zero-length scan ignored");
    return r;
  }
  if (!odom.isFinite()) {
    r.status = ScanStatus::kRejectedBadOdometry;
    log(LogLevel::kWarn, "scan ignored: odometry pose is not finite");
    return r;
  }
  if (!std::isfinite(scan.angle_min) || !std::isfinite(scan.angle_increment)) {
    r.status = ScanStatus::kRejectedBadGeometry;
    log(LogLevel::kWarn, "scan ignored: angle_min or angle_increment is not finite");
    return r;
  }
  if (!std::isfinite(scan.stamp) || (have_stamp_ && scan.stamp < last_stamp_)) {
    r.status = ScanStatus::kRejectedTimeBackwards;
    std::ostringstream os;
    os.precision(15);
    os << "scan ignored: time went backwards (" << scan.stamp << " < " << last_stamp_ << ")";
    log(LogLevel::kWarn, os.str());
    return r;
  }
  if (last_beam_count_ != 0 && scan.ranges.size() != last_beam_count_) {
    std::ostringstream os;
    os << "beam count changed from " << last_beam_count_ << " to " << scan.ranges.size()
       << "; beam angles are taken from each scan";
    log(LogLevel::kWarn, os.str());
  }
  last_beam_count_ = scan.ranges.size();

  const PreparedScan ps = matcher_.prepare(scan, laser_pose_);
  r.beams = ps.stats;
  r.matching_beams = static_cast<int>(ps.match.size());
  const int n = opt_.particles;

  if (!initialized_) {
    if (ps.beams.empty()) {
      r.status = ScanStatus::kNoValidBeams;
      log(LogLevel::kWarn, "first scan has no usable beam; waiting for another to initialise");
      return r;
    }
    // The initial extent is taken around the first pose: the same as slam_gmapping when the
    // odometry starts near 0, and no huge empty map when a log's odometry starts far away.
    GridMap map(opt_.delta, odom.x + opt_.xmin, odom.y + opt_.ymin, odom.x + opt_.xmax, odom.y + opt_.ymax);
    matcher_.registerScan(&map, odom, ps);
    auto node = std::make_shared<TrajectoryNode>();
    node->pose = odom;
    node->stamp = scan.stamp;
    node->seq = seq;
    particles_.clear();
    particles_.reserve(n);
    for (int i = 0; i < n; ++i) {
      particles_.emplace_back(map);  // all particles share the first map's tiles
      particles_.back().pose = odom;
      particles_.back().node = node;
    }
    initialized_ = true;
    have_stamp_ = true;
    last_stamp_ = last_update_stamp_ = scan.stamp;
    last_odom_ = last_update_odom_ = odom;
    r.status = ScanStatus::kInitialized;
    r.neff = n;
    return r;
  }

  Pose2 d = odom.ominus(last_odom_);
  double step_len = std::hypot(d.x, d.y);
  if (step_len > kOdometryResetJump) {
    // No robot travels this far between two scans: the odometry was reset or is corrupt. The
    // particles stay where they are and the new odometry frame is followed from here on
    // (applying the jump would throw the particles, and the maps they grow, kilometres away).
    std::ostringstream os;
    os << "odometry jumped " << step_len << " m between two scans: taken as an odometry reset, motion ignored";
    log(LogLevel::kError, os.str());
    last_odom_ = odom;
    d = Pose2();
    step_len = 0.0;
    odom_reset_since_update_ = true;
  } else if (step_len > 5.0) {
    std::ostringstream os;
    os << "odometry jumped " << step_len << " m between two scans";
    log(LogLevel::kWarn, os.str());
  }
  // With calibrate_motion the particles move by the calibrated odometry (the identity until a
  // stretch was learnt).
  const Pose2 dm = opt_.calibrate_odometry && opt_.calibrate_motion ? calib_.apply(d) : d;
  motion_.propagate(dm, &prior_rel_, &prior_cov_);
  // Motion: every scan moves every particle (GMapping samples on each odometry reading).
  for (int i = 0; i < n; ++i) {
    Rng rng(opt_.seed, seq, static_cast<uint64_t>(i));
    particles_[i].pose = motion_.drawStep(particles_[i].pose, dm, rng);
  }
  linear_distance_ += step_len;
  angular_distance_ += std::fabs(d.theta);
  last_odom_ = odom;
  last_stamp_ = scan.stamp;

  if (ps.match.empty()) {
    r.status = ScanStatus::kNoValidBeams;
    log(LogLevel::kDebug, "scan has no beam to match; motion only");
    return r;
  }
  const bool due = linear_distance_ >= opt_.linearUpdate || angular_distance_ >= opt_.angularUpdate ||
                   (opt_.temporalUpdate >= 0.0 && scan.stamp - last_update_stamp_ > opt_.temporalUpdate);
  if (!due) {
    r.status = ScanStatus::kMotionOnly;
    return r;
  }

  // Scan matching + improved proposal (Grisetti et al. 2007, eq. 3.1-3.3), per particle: the K
  // poses around the match are weighted by p(z | m, x_j), times, with options.proposal_prior,
  // p(x_j | x_{t-1}, u): the motion model's Gaussian for the odometry since the particle's pose
  // at the last update (prior_rel_, prior_cov_). Without motion (a temporalUpdate while
  // standing still) that Gaussian is degenerate and only the likelihood is used.
  const bool use_prior = opt_.proposal_prior && prior_cov_(0, 0) > 1e-12 && prior_cov_(1, 1) > 1e-12 &&
                         prior_cov_(2, 2) > 1e-12;
  const Eigen::Matrix3d prior_info = use_prior ? Eigen::Matrix3d(prior_cov_.inverse()) : Eigen::Matrix3d::Zero();
  const int nl = opt_.llsamplestep > 0.0 ? static_cast<int>(std::floor(opt_.llsamplerange / opt_.llsamplestep + 1e-9)) : 0;
  const int na = opt_.lasamplestep > 0.0 ? static_cast<int>(std::floor(opt_.lasamplerange / opt_.lasamplestep + 1e-9)) : 0;
  std::vector<Pose2> matched(n);
  pool_.parallelFor(n, [&](int i) {
    particles_[i].last_score = matcher_.optimize(particles_[i].map, particles_[i].pose, ps, &matched[i]);
  });
  if (opt_.wide_search) r.wide_search_moved = wideSearch(ps, &matched);

  pool_.parallelFor(n, [&](int i) {
    Particle& p = particles_[i];
    const Pose2 last = p.node->pose;  // the particle's pose at the last update
    auto logPrior = [&](const Pose2& q) {
      if (!use_prior) return 0.0;
      const Pose2 rel = q.ominus(last);
      const Eigen::Vector3d e(rel.x - prior_rel_.x, rel.y - prior_rel_.y, normalizeAngle(rel.theta - prior_rel_.theta));
      return -0.5 * e.dot(prior_info * e);
    };
    const Pose2 corrected = matched[i];
    const double s = p.last_score;
    double logw;
    if (s > opt_.minimumScore) {
      std::vector<double> ls;
      std::vector<Eigen::Vector3d> xs;
      ls.reserve((2 * nl + 1) * (2 * nl + 1) * (2 * na + 1));
      xs.reserve(ls.capacity());
      double lmax = -std::numeric_limits<double>::infinity();
      for (int ix = -nl; ix <= nl; ++ix)
        for (int iy = -nl; iy <= nl; ++iy)
          for (int it = -na; it <= na; ++it) {
            const Eigen::Vector3d off(ix * opt_.llsamplestep, iy * opt_.llsamplestep, it * opt_.lasamplestep);
            const Pose2 q(corrected.x + off.x(), corrected.y + off.y(), normalizeAngle(corrected.theta + off.z()));
            double l;
            matcher_.likelihoodAndScore(p.map, q, ps, &l, nullptr);
            l += logPrior(q);
            ls.push_back(l);
            xs.push_back(off);
            lmax = std::max(lmax, l);
          }
      double eta = 0.0;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (size_t j = 0; j < ls.size(); ++j) {
        ls[j] = std::exp(ls[j] - lmax);
        eta += ls[j];
        mean += ls[j] * xs[j];
      }
      mean /= eta;
      Eigen::Vector3d sample = opt_.proposal_at_match ? Eigen::Vector3d::Zero() : mean;
      if (opt_.sample_proposal) {  // draw from the Gaussian approximation of the proposal
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (size_t j = 0; j < ls.size(); ++j) {
          const Eigen::Vector3d e = xs[j] - mean;
          cov += ls[j] * e * e.transpose();
        }
        cov /= eta;
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
        Rng rng(opt_.seed, seq, kProposalStream + static_cast<uint64_t>(i));
        const Eigen::Vector3d z(rng.normal(), rng.normal(), rng.normal());
        const Eigen::Vector3d sd = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
        sample += es.eigenvectors() * sd.cwiseProduct(z);
      }
      p.pose = Pose2(corrected.x + sample.x(), corrected.y + sample.y(), normalizeAngle(corrected.theta + sample.z()));
      // eq. 3.3: the weight grows by eta, the sum of the (prior-weighted) likelihoods; its log from
      // the shifted sum (log-sum-exp), divided by K (a constant for every particle).
      logw = lmax + std::log(eta / static_cast<double>(ls.size()));
    } else {
      double l;
      matcher_.likelihoodAndScore(p.map, p.pose, ps, &l, nullptr);
      logw = l + logPrior(p.pose);
    }
    p.weight += logw;
    p.weight_sum += logw;
  });

  normalizeWeights();
  r.neff = last_neff_;
  const int best = bestParticleIndex();
  r.best_score = particles_[best].last_score;
  r.score_ratio = ps.match.empty() ? 0.0 : r.best_score / static_cast<double>(ps.match.size());
  matcher_.consistency(particles_[best].map, particles_[best].pose, ps, &r.supported_hits, &r.conflicting_hits,
                       &r.crossing_beams);
  if (last_neff_ < opt_.resampleThreshold * n) {
    resample(seq);
    r.resampled = true;
  }

  pool_.parallelFor(n, [&](int i) {
    Particle& p = particles_[i];
    matcher_.registerScan(&p.map, p.pose, ps);
    auto node = std::make_shared<TrajectoryNode>();
    node->pose = p.pose;
    node->stamp = scan.stamp;
    node->seq = seq;
    node->parent = std::move(p.node);
    p.node = std::move(node);
  });
  if (opt_.calibrate_odometry) {
    // Learn from the best particle's corrected motion since its previous update against the
    // odometry's over the same stretch (not across an odometry reset).
    const TrajectoryNode& nb = *particles_[bestParticleIndex()].node;
    if (nb.parent && !odom_reset_since_update_) calib_.add(odom.ominus(last_update_odom_), nb.pose.ominus(nb.parent->pose));
  }
  last_update_odom_ = odom;
  odom_reset_since_update_ = false;
  linear_distance_ = angular_distance_ = 0.0;
  prior_rel_ = Pose2();
  prior_cov_.setZero();
  last_update_stamp_ = scan.stamp;
  updates_++;
  r.status = ScanStatus::kUpdated;
  return r;
}

int RbpfSlam::wideSearch(const PreparedScan& ps, std::vector<Pose2>* matched) {
  const int n = static_cast<int>(particles_.size());
  int top = 0;
  for (int i = 1; i < n; ++i)
    if (particles_[i].last_score > particles_[top].last_score) top = i;
  const double beams = static_cast<double>(ps.match.size());
  const double ratio = particles_[top].last_score / beams;
  if (!(ratio < opt_.wide_search_ratio)) return 0;
  // Search around the best-matching particle's pose before the hill climb (its odometry guess),
  // then offer every particle the same correction, in its own robot frame, as a second start.
  Pose2 found;
  double runner_up = 0.0;
  const double s = matcher_.wideSearch(particles_[top].map, particles_[top].pose, ps, opt_.wide_search_range,
                                       opt_.wide_search_angle, &found, &runner_up, &pool_);
  if (!(s > kWideSearchGain * particles_[top].last_score) || !(s >= kWideSearchMinRatio * beams) ||
      runner_up > kWideSearchMaxRunnerUp) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(2) << "scan match poor (score ratio " << ratio
       << "): the wide search found nothing better or nothing unique (score ratio " << s / beams
       << ", a distinct place scores " << runner_up << " of it)";
    log(LogLevel::kInfo, os.str());
    return 0;
  }
  const Pose2 correction = found.ominus(particles_[top].pose);  // in the robot frame
  std::vector<char> moved(n, 0);
  pool_.parallelFor(n, [&](int i) {
    Particle& p = particles_[i];
    Pose2 q;
    const double sq = matcher_.optimize(p.map, p.pose.oplus(correction), ps, &q);
    if (sq > kWideSearchGain * p.last_score && sq >= kWideSearchMinRatio * beams) {
      (*matched)[i] = q;
      p.last_score = sq;
      moved[i] = 1;
    }
  });
  int count = 0;
  for (char m : moved) count += m;
  std::ostringstream os;
  os << std::fixed << std::setprecision(2) << "scan match poor (score ratio " << ratio
     << "): wide search moved " << count << " of " << n << " particles by (" << correction.x << " m, "
     << correction.y << " m, " << correction.theta * 180.0 / M_PI << " deg), score ratio " << s / beams;
  log(LogLevel::kWarn, os.str());
  return count;
}

void RbpfSlam::normalizeWeights() {
  const int n = static_cast<int>(particles_.size());
  const double gain = 1.0 / (opt_.ogain * n);
  double lmax = -std::numeric_limits<double>::infinity();
  for (const auto& p : particles_) lmax = std::max(lmax, p.weight);
  weights_.resize(n);
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    weights_[i] = std::exp(gain * (particles_[i].weight - lmax));
    sum += weights_[i];
  }
  for (double& w : weights_) w /= sum;
  last_neff_ = effectiveSampleSize(weights_);
}

void RbpfSlam::resample(uint64_t step) {
  const int n = static_cast<int>(particles_.size());
  Rng rng(opt_.seed, step, kResampleStream);
  const std::vector<int> idx = lowVarianceResample(weights_, rng.uniform());
  std::vector<Particle> next;
  next.reserve(n);
  for (int i : idx) {
    next.push_back(particles_[i]);  // shares map tiles and history
    next.back().weight = 0.0;
  }
  particles_.swap(next);
  weights_.assign(n, 1.0 / n);
  resamplings_++;
}

int RbpfSlam::bestParticleIndex() const {
  int best = 0;
  for (size_t i = 1; i < particles_.size(); ++i)
    if (particles_[i].weight_sum > particles_[best].weight_sum) best = static_cast<int>(i);
  return best;
}

Pose2 RbpfSlam::bestPose() const {
  if (particles_.empty()) return last_odom_;
  return particles_[bestParticleIndex()].pose;
}

Pose2 RbpfSlam::mapToOdom() const {
  const Pose2 odom_inv = Pose2().ominus(last_odom_);
  if (opt_.calibrate_odometry && !opt_.calibrate_motion && initialized_ && !odom_reset_since_update_) {
    // The best particle's pose at its last update, moved on by the calibrated odometry since then
    // (what slam_offline's forward placement gives the scans between updates).
    const Particle& b = particles_[bestParticleIndex()];
    if (b.node) return b.node->pose.oplus(calib_.apply(last_odom_.ominus(last_update_odom_))).oplus(odom_inv);
  }
  return bestPose().oplus(odom_inv);
}

double RbpfSlam::weightEntropy() const { return mrslam::weightEntropy(weights_); }

OccupancyGrid RbpfSlam::map() const {
  if (particles_.empty()) {
    GridMap empty(opt_.delta, opt_.xmin, opt_.ymin, opt_.xmax, opt_.ymax);
    return empty.toOccupancyGrid(opt_.occ_thresh);
  }
  return particles_[bestParticleIndex()].map.toOccupancyGrid(opt_.occ_thresh);
}

std::vector<TrajectoryNode> RbpfSlam::bestTrajectory() const {
  std::vector<TrajectoryNode> out;
  if (particles_.empty()) return out;
  for (const TrajectoryNode* n = particles_[bestParticleIndex()].node.get(); n; n = n->parent.get()) {
    TrajectoryNode copy;
    copy.pose = n->pose;
    copy.stamp = n->stamp;
    copy.seq = n->seq;
    out.push_back(std::move(copy));
  }
  std::reverse(out.begin(), out.end());
  return out;
}

}  // namespace mrslam
