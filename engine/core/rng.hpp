// Counter-based random numbers: a value is a pure function of (seed, stream, counter), so the
// noise a cell receives does not depend on thread count, memory order or how many other draws
// happened before it (the HOOMD-blue practice). The mixer is SplitMix64's finaliser applied
// twice over the combined key, which passes BigCrush for sequential counters.
#pragma once

#include <cstdint>

namespace colony {

enum class RngStream : std::uint64_t {
  DivisionLength = 1,  // per-cell division length noise, counter = cell id
  DivisionAngle = 2,   // per-daughter orientation noise, counter = daughter id
  InitialState = 3,    // initial condition, counter = initial cell index * 8 + k
};

inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

inline std::uint64_t random_bits(std::uint64_t seed, RngStream stream, std::uint64_t counter) {
  return mix64(mix64(seed ^ (static_cast<std::uint64_t>(stream) << 56)) ^ mix64(counter));
}

// Uniform in [0, 1), 53 random bits.
inline double random_uniform(std::uint64_t seed, RngStream stream, std::uint64_t counter) {
  return static_cast<double>(random_bits(seed, stream, counter) >> 11) * 0x1.0p-53;
}

// Uniform in [-1, 1).
inline double random_symmetric(std::uint64_t seed, RngStream stream, std::uint64_t counter) {
  return 2.0 * random_uniform(seed, stream, counter) - 1.0;
}

}  // namespace colony
