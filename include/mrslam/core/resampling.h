/**
 * @file resampling.h
 * @brief Effective sample size, weight entropy and low-variance resampling.
 */
#ifndef MRSLAM_CORE_RESAMPLING_H
#define MRSLAM_CORE_RESAMPLING_H

#include <cmath>
#include <vector>

namespace mrslam {

/** @brief Neff = 1 / sum(w_i^2) of normalised weights (Grisetti et al. 2007, eq. 3.4). */
inline double effectiveSampleSize(const std::vector<double>& w) {
  double sq = 0.0;
  for (double x : w) sq += x * x;
  return sq > 0.0 ? 1.0 / sq : 0.0;
}

/** @brief Shannon entropy -sum(w ln w) of normalised weights [nats]. */
inline double weightEntropy(const std::vector<double>& w) {
  double h = 0.0;
  for (double x : w)
    if (x > 0.0) h -= x * std::log(x);
  return h;
}

/**
 * @brief Low-variance (systematic) resampling, as GMapping's uniform_resampler.
 * @param w normalised weights
 * @param u uniform draw in [0, 1): the offset of the comb
 * @return w.size() indices; particle i appears floor(N w_i) or ceil(N w_i) times
 */
inline std::vector<int> lowVarianceResample(const std::vector<double>& w, double u) {
  const int n = static_cast<int>(w.size());
  std::vector<int> idx;
  idx.reserve(n);
  if (n == 0) return idx;
  const double interval = 1.0 / n;
  double target = interval * u;
  double cum = 0.0;
  for (int i = 0; i < n && static_cast<int>(idx.size()) < n; ++i) {
    cum += w[i];
    while (cum > target && static_cast<int>(idx.size()) < n) {
      idx.push_back(i);
      target += interval;
    }
  }
  while (static_cast<int>(idx.size()) < n) idx.push_back(n - 1);  // guards against rounding of sum(w)
  return idx;
}

}  // namespace mrslam

#endif  // MRSLAM_CORE_RESAMPLING_H
