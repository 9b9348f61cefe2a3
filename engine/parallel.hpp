// When to split a loop across threads. Below this many items the fork/join costs more than
// the loop (measured: radial2d from 1 to 1e4 cells ran 2x slower on 2 threads than on 1
// before loops this small were kept serial). 4096 until rkc2's per-stage loops over the
// ~1,650 mobile cells of a W = 60 um strip ran serially while the other thread waited: at 1024
// that strip ran 1.19x faster (0 -> 2.5 h, three runs each alternated: 23.4 s against 27.9 s;
// 512 gave 25.9 s), and radial2d to 1.4 h the same (12.2 s against 12.4 s). Results never
// depend on it: every parallel loop is deterministic for any thread count.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace colony {
inline constexpr std::size_t kParallelMinItems = 1024;

// Sum of f(i) over i in [0, n), added in fixed blocks of 2048 and then block by block: the
// same bits for any thread count.
template <class F>
double fixed_block_sum(std::size_t n, F&& f) {
  constexpr std::size_t kBlock = 2048;
  const std::size_t nb = (n + kBlock - 1) / kBlock;
  std::vector<double> part(nb, 0.0);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems && nb > 1)
  for (std::size_t b = 0; b < nb; ++b) {
    double s = 0;
    const std::size_t end = std::min(n, (b + 1) * kBlock);
    for (std::size_t i = b * kBlock; i < end; ++i) s += f(i);
    part[b] = s;
  }
  double s = 0;
  for (double v : part) s += v;
  return s;
}

// Exclusive prefix counts of keep(i) over i in [0, n): before[i] = how many of [0, i) are kept;
// before[n] the total. Two passes over fixed blocks (count, then scan), so the serial part is
// one add per block.
template <class F>
void parallel_prefix_count(std::size_t n, std::vector<std::uint32_t>& before, F&& keep) {
  constexpr std::size_t kBlock = 4096;
  const std::size_t nb = (n + kBlock - 1) / kBlock;
  before.resize(n + 1);
  std::vector<std::uint32_t> base(nb + 1, 0);
#pragma omp parallel if (n >= kParallelMinItems && nb > 1)
  {
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < nb; ++b) {
      std::uint32_t k = 0;
      const std::size_t end = std::min(n, (b + 1) * kBlock);
      for (std::size_t i = b * kBlock; i < end; ++i) k += keep(i) ? 1u : 0u;
      base[b + 1] = k;
    }
#pragma omp single
    for (std::size_t b = 0; b < nb; ++b) base[b + 1] += base[b];
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < nb; ++b) {
      std::uint32_t k = base[b];
      const std::size_t end = std::min(n, (b + 1) * kBlock);
      for (std::size_t i = b * kBlock; i < end; ++i) {
        before[i] = k;
        k += keep(i) ? 1u : 0u;
      }
    }
  }
  before[n] = base[nb];
}
}  // namespace colony
