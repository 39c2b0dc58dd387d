#include "mrslam/core/odometry_source.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mrslam {

namespace {
constexpr double kMaxStretchError = 0.09;  // [m^2]
}  // namespace

void sortByStamp(std::vector<OdomSample>* samples) {
  std::stable_sort(samples->begin(), samples->end(),
                   [](const OdomSample& a, const OdomSample& b) { return a.stamp < b.stamp; });
}

bool odometryAt(const std::vector<OdomSample>& samples, double t, double max_hold, Pose2* p) {
  if (samples.empty() || !std::isfinite(t)) return false;
  auto hi = std::lower_bound(samples.begin(), samples.end(), t,
                             [](const OdomSample& s, double v) { return s.stamp < v; });
  if (hi == samples.end()) {
    if (t - samples.back().stamp > max_hold) return false;
    *p = samples.back().pose;
    return true;
  }
  if (hi == samples.begin()) {
    if (hi->stamp - t > max_hold) return false;
    *p = hi->pose;
    return true;
  }
  const OdomSample& a = *(hi - 1);
  const OdomSample& b = *hi;
  const double w = b.stamp > a.stamp ? (t - a.stamp) / (b.stamp - a.stamp) : 0.0;
  const Pose2 d = b.pose.ominus(a.pose);
  *p = a.pose.oplus(Pose2(w * d.x, w * d.y, w * d.theta));
  return true;
}

std::vector<Pose2> interpolateOdometry(const std::vector<OdomSample>& samples, const std::vector<double>& stamps,
                                       double latency) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Pose2> out(stamps.size(), Pose2(nan, nan, nan));
  for (size_t k = 0; k < stamps.size(); ++k)
    odometryAt(samples, stamps[k] + latency, std::numeric_limits<double>::infinity(), &out[k]);
  return out;
}

double predictionError(const std::vector<Pose2>& odom, const std::vector<uint64_t>& updates,
                       const std::unordered_map<uint64_t, Pose2>& corrected, double prior,
                       std::unordered_map<uint64_t, OdometryCalibration>* after) {
  OdometryCalibration cal(prior);
  double sum = 0.0;
  long n = 0;
  for (size_t k = 0; k < updates.size(); ++k) {
    const uint64_t b = updates[k];
    if (k > 0) {
      const uint64_t a = updates[k - 1];
      const auto ca = corrected.find(a), cb = corrected.find(b);
      if (a >= odom.size() || b >= odom.size() || ca == corrected.end() || cb == corrected.end())
        return std::numeric_limits<double>::infinity();
      const Pose2 d = odom[b].ominus(odom[a]);
      const Pose2 c = cb->second.ominus(ca->second);
      if (!d.isFinite() || !c.isFinite()) return std::numeric_limits<double>::infinity();
      const Pose2 p = cal.apply(d);
      const double ex = c.x - p.x, ey = c.y - p.y, et = normalizeAngle(c.theta - p.theta);
      // Truncated at (0.3 m)^2, the size of a stretch OdometryCalibration::add() rejects (a
      // relocalisation, a wide-search jump, an odometry reset): one such stretch must not decide.
      sum += std::min(ex * ex + ey * ey + 0.25 * et * et, kMaxStretchError);
      ++n;
      cal.add(d, c);
    }
    if (after) after->emplace(b, cal);
  }
  return n > 0 ? sum / n : std::numeric_limits<double>::infinity();
}

OdometryChoice chooseOdometry(const std::vector<Pose2>& own, const std::vector<OdomSample>& samples,
                              const std::vector<double>& stamps, const std::vector<uint64_t>& updates,
                              const std::unordered_map<uint64_t, Pose2>& corrected, double prior,
                              double max_latency, double step, double margin, int min_stretches) {
  OdometryChoice c;
  c.own_error = predictionError(own, updates, corrected, prior);
  c.best_error = std::numeric_limits<double>::infinity();
  if (samples.size() < 2 || static_cast<int>(updates.size()) < min_stretches + 1 || !(step > 0.0) ||
      stamps.size() != own.size())
    return c;
  const int steps = static_cast<int>(std::floor(max_latency / step + 1e-9));
  std::vector<Pose2> best;  // the best candidate's odometry, kept rather than interpolated again
  for (int i = -steps; i <= steps; ++i) {
    const double lat = i * step;
    std::vector<Pose2> odom = interpolateOdometry(samples, stamps, lat);
    const double e = predictionError(odom, updates, corrected, prior);
    if (e < c.best_error) {
      c.best_error = e;
      c.best_latency = lat;
      best.swap(odom);
    }
  }
  if (c.best_error < margin * c.own_error) {
    c.use_samples = true;
    c.latency = c.best_latency;
    c.odom.swap(best);
    predictionError(c.odom, updates, corrected, prior, &c.calibration);
  }
  return c;
}

}  // namespace mrslam
