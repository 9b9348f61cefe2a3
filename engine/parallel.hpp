// When to split a loop across threads. Below this many items the fork/join costs more than
// the loop (measured: radial2d from 1 to 1e4 cells ran 2x slower on 2 threads than on 1
// before loops this small were kept serial). Results never depend on it: every parallel loop
// is deterministic for any thread count.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace colony {
inline constexpr std::size_t kParallelMinItems = 4096;

// Sum of f(i) over i in [0, n), added in fixed blocks of 2048 and then block by block: the
// same bits for any thread count.
template <class F>
double fixed_block_sum(std::size_t n, F&& f) {
  constexpr std::size_t kBlock = 2048;
  const std::size_t nb = (n + kBlock - 1) / kBlock;
  std::vector<double> part(nb, 0.0);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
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
}  // namespace colony
