/**
 * @file rng.h
 * @brief Small, fast, seedable random generator (xoshiro256**) with a Gaussian sampler.
 *
 * Every random draw of the filter comes from an Rng seeded from (seed, step, particle), so the
 * result does not depend on how particles are scheduled on threads.
 */
#ifndef MRSLAM_CORE_RNG_H
#define MRSLAM_CORE_RNG_H

#include <cmath>
#include <cstdint>

namespace mrslam {

/** @brief SplitMix64 step, used to expand seeds. */
inline uint64_t splitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/** @brief xoshiro256** generator with uniform and normal draws. */
class Rng {
 public:
  /** @brief Seeds from up to three integers (e.g. seed, step, particle index). */
  explicit Rng(uint64_t a = 0, uint64_t b = 0, uint64_t c = 0) {
    uint64_t st = a * 0x9E3779B97F4A7C15ULL ^ (b + 0x632BE59BD9B4E019ULL) * 0xC2B2AE3D27D4EB4FULL ^
                  (c + 0x165667B19E3779F9ULL) * 0xD6E8FEB86659FD93ULL;
    for (auto& v : s_) v = splitMix64(st);
  }

  uint64_t next() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /** @brief Uniform in [0, 1). */
  double uniform() { return (next() >> 11) * (1.0 / 9007199254740992.0); }

  /** @brief Standard normal draw (Box-Muller, caches the second value). */
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 1e-300) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

  /** @brief Zero-mean Gaussian with standard deviation @p sigma (0 if sigma <= 0). */
  double gaussian(double sigma) { return sigma > 0.0 ? sigma * normal() : 0.0; }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_RNG_H
