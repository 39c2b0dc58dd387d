#include "mrslam/core/odometry_source.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mrslam {

namespace {
constexpr double kMaxStretchError = 0.09;  // [m^2]
}  // namespace

std::vector<Pose2> interpolateOdometry(const std::vector<OdomSample>& samples, const std::vector<double>& stamps,
                                       double latency) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Pose2> out(stamps.size(), Pose2(nan, nan, nan));
  if (samples.empty()) return out;
  std::vector<double> t(samples.size()), th(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    t[i] = samples[i].stamp;
    th[i] = i == 0 ? samples[0].pose.theta : th[i - 1] + normalizeAngle(samples[i].pose.theta - samples[i - 1].pose.theta);
  }
  for (size_t k = 0; k < stamps.size(); ++k) {
    const double q = stamps[k] + latency;
    if (!std::isfinite(q)) continue;
    const size_t hi = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), q) - t.begin());
    if (hi == 0) {
      out[k] = samples.front().pose;
      continue;
    }
    if (hi == t.size()) {
      out[k] = samples.back().pose;
      continue;
    }
    const size_t lo = hi - 1;
    const double span = t[hi] - t[lo];
    const double w = span > 0.0 ? (q - t[lo]) / span : 0.0;
    const Pose2& a = samples[lo].pose;
    const Pose2& b = samples[hi].pose;
    out[k] = Pose2(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y), normalizeAngle(th[lo] + w * (th[hi] - th[lo])));
  }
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
  for (int i = -steps; i <= steps; ++i) {
    const double lat = i * step;
    const double e = predictionError(interpolateOdometry(samples, stamps, lat), updates, corrected, prior);
    if (e < c.best_error) {
      c.best_error = e;
      c.best_latency = lat;
    }
  }
  if (c.best_error < margin * c.own_error) {
    c.use_samples = true;
    c.latency = c.best_latency;
    c.odom = interpolateOdometry(samples, stamps, c.latency);
    predictionError(c.odom, updates, corrected, prior, &c.calibration);
  }
  return c;
}

}  // namespace mrslam
