// Seeded random streams for the simulator: the reason a run is reproducible.
//
// Every random quantity of `earmag sim` is drawn from a stream named after
// what it is for ("u0/left/mag-noise", "u0/unlocks"), seeded from the run's
// seed and that name. Two consequences: the same seed and scenario give the
// same numbers on every run (bit-identical output), and the numbers of one
// stream do not depend on how often another stream was used, so the message
// merge may evaluate sensors in any order and adding a user does not change
// the first user's data.
//
// The generator is xoshiro256** (Blackman & Vigna) seeded through splitmix64,
// and normal deviates come from Box-Muller written out here: the standard
// library's distributions are implementation-defined, so using them would tie
// the output to one standard library.
#pragma once

#include <cmath>
#include <cstdint>
#include <string_view>

namespace earmag::sim {

class Rng {
 public:
  // A stream for `name` under `seed`: FNV-1a of the name, mixed with the seed.
  Rng(uint64_t seed, std::string_view name) {
    uint64_t h = 0xcbf29ce484222325ULL;  // FNV-1a 64-bit offset basis
    for (char c : name) {
      h ^= static_cast<uint8_t>(c);
      h *= 0x100000001b3ULL;  // FNV-1a 64-bit prime
    }
    uint64_t state = seed ^ mix(h);
    for (uint64_t& word : s_) word = splitmix_next(state);
  }

  uint64_t next_u64() {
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

  // Uniform in [0, 1), 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  // Standard normal deviate (Box-Muller; one of the pair is used, so a stream
  // consumes exactly two uniforms per call whatever happened before).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]: log() stays finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double normal(double sigma) { return sigma * normal(); }

  double exponential(double mean) { return -mean * std::log(1.0 - uniform()); }
  bool bernoulli(double p) { return uniform() < p; }
  double sign() { return uniform() < 0.5 ? -1.0 : 1.0; }
  // Uniform index in [0, n), n > 0.
  uint64_t index(uint64_t n) { return static_cast<uint64_t>(uniform() * static_cast<double>(n)) % n; }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  // splitmix64 (Steele, Lea & Flood): advances state and returns a well-mixed word.
  static uint64_t splitmix_next(uint64_t& state) {
    uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  static uint64_t mix(uint64_t x) { return splitmix_next(x); }

  uint64_t s_[4];
};

}  // namespace earmag::sim
