// The project's own noise generator: xoshiro256** seeded through splitmix64,
// with Box-Muller for Gaussian samples. std::normal_distribution is not used
// because its algorithm differs between standard libraries, and runs must be
// bit-for-bit reproducible wherever they are replayed.
//
// Real-time safe: no allocation, no locks, no system calls.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>

namespace relayrig::plantsim {

/// splitmix64 (Steele, Lea, Flood 2014): the recommended seeder of xoshiro.
constexpr std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/// Seed of experiment `experiment_index` of a run: every reset starts a new
/// experiment whose noise stream is independent of the others but fixed by
/// (run_seed, experiment_index) alone.
constexpr std::uint64_t experiment_seed(std::uint64_t run_seed, std::uint64_t experiment_index) {
  std::uint64_t s = run_seed;
  const std::uint64_t a = splitmix64(s);
  std::uint64_t t = experiment_index ^ 0xD1B54A32D192ED03ULL;
  const std::uint64_t b = splitmix64(t);
  std::uint64_t u = a ^ (b + 0x632BE59BD9B4E019ULL + (a << 6) + (a >> 2));
  return splitmix64(u);
}

/// xoshiro256** 1.0 (Blackman, Vigna 2018) with a Box-Muller Gaussian.
class noise_rng {
 public:
  explicit noise_rng(std::uint64_t seed = 0) { reseed(seed); }

  void reseed(std::uint64_t seed) {
    std::uint64_t sm = seed;
    for (auto& w : s_) w = splitmix64(sm);
    has_spare_ = false;
  }

  std::uint64_t next_u64() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /// Uniform in (0, 1]: 53 random bits, never 0 so that log() is finite.
  double uniform_open0() { return (static_cast<double>(next_u64() >> 11) + 1.0) * 0x1.0p-53; }

  /// Standard normal sample (Box-Muller, both values of a pair used).
  double gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = uniform_open0();
    const double u2 = uniform_open0();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double phi = 2.0 * std::numbers::pi * u2;
    spare_ = r * std::sin(phi);
    has_spare_ = true;
    return r * std::cos(phi);
  }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4]{};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace relayrig::plantsim
