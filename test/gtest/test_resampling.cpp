#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "mrslam/core/resampling.h"
#include "mrslam/core/rng.h"

using namespace mrslam;

TEST(Resampling, NeffOfUniformAndDegenerateWeights) {
  EXPECT_NEAR(effectiveSampleSize(std::vector<double>(30, 1.0 / 30)), 30.0, 1e-9);
  std::vector<double> one(30, 0.0);
  one[7] = 1.0;
  EXPECT_NEAR(effectiveSampleSize(one), 1.0, 1e-12);
  EXPECT_NEAR(effectiveSampleSize({0.5, 0.5, 0.0, 0.0}), 2.0, 1e-12);
}

TEST(Resampling, EntropyBounds) {
  EXPECT_NEAR(weightEntropy(std::vector<double>(8, 0.125)), std::log(8.0), 1e-12);
  EXPECT_NEAR(weightEntropy({1.0, 0.0, 0.0}), 0.0, 1e-12);
}

TEST(Resampling, LowVarianceCountsAreFloorOrCeil) {
  Rng rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + static_cast<int>(rng.uniform() * 50);
    std::vector<double> w(n);
    double sum = 0;
    for (auto& x : w) sum += (x = rng.uniform() * rng.uniform());
    for (auto& x : w) x /= sum;
    const auto idx = lowVarianceResample(w, rng.uniform());
    ASSERT_EQ(static_cast<int>(idx.size()), n);
    std::vector<int> count(n, 0);
    for (size_t k = 0; k < idx.size(); ++k) {
      ASSERT_GE(idx[k], 0);
      ASSERT_LT(idx[k], n);
      if (k) ASSERT_GE(idx[k], idx[k - 1]);  // sorted: the comb walks the weights once
      count[idx[k]]++;
    }
    for (int i = 0; i < n; ++i) {
      EXPECT_GE(count[i], static_cast<int>(std::floor(n * w[i] - 1e-9)));
      EXPECT_LE(count[i], static_cast<int>(std::ceil(n * w[i] + 1e-9)));
    }
  }
}

TEST(Resampling, UniformWeightsKeepEveryParticle) {
  const auto idx = lowVarianceResample(std::vector<double>(10, 0.1), 0.37);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(idx[i], i);
}

TEST(Resampling, UnbiasedInExpectation) {
  const std::vector<double> w = {0.05, 0.6, 0.15, 0.2};
  std::vector<double> mean(4, 0.0);
  Rng rng(11);
  const int trials = 20000;
  for (int t = 0; t < trials; ++t)
    for (int i : lowVarianceResample(w, rng.uniform())) mean[i] += 1.0 / (trials * 4.0);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mean[i], w[i], 0.005);
}
