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
#include <stdexcept>
#include <utility>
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

// Where a loop splits its range between T threads, as fractions 0 = cut(0) < ... < cut(T) = 1,
// moved after each run towards equal busy time per thread. For loops whose results do not
// depend on the split (each item computed by one thread, in a fixed order), so the split can
// follow the work and the machine: timing moves work between threads, never results. Static
// halves left the contact passes of a W = 500 um strip's second thread 1.3x busier than the
// first (the front's cells cost more per pair: docs/BENCHMARKS.md).
class AdaptiveSplit {
 public:
  double cut(std::size_t k, std::size_t T) const {
    if (cut_.size() != T + 1) return static_cast<double>(k) / static_cast<double>(T);
    return cut_[k];
  }
  // Sets the boundaries (cuts[0] = 0 < ... < cuts[T] = 1), e.g. to test that results do not
  // depend on them. Anything else is refused: a cut out of order would leave cells to no thread.
  void set(std::vector<double> cuts) {
    bool ok = cuts.size() >= 2 && cuts.front() == 0.0 && cuts.back() == 1.0;
    for (std::size_t k = 1; ok && k < cuts.size(); ++k) ok = cuts[k - 1] < cuts[k];
    if (!ok) throw std::invalid_argument("AdaptiveSplit::set: cuts must rise from 0 to 1");
    cut_ = std::move(cuts);
  }
  // After a run on T threads in which thread t had [cut(t), cut(t + 1)) and was busy busy[t]
  // seconds: the density of work in each part is taken as uniform, and every boundary moves
  // half way to where it would give each thread the same time (half way: one run's timing is
  // noisy). Every thread keeps at least kMinShare / T of the range.
  void update(const double* busy, std::size_t T) {
    if (T < 2) return;
    if (cut_.size() != T + 1) {
      cut_.resize(T + 1);
      for (std::size_t k = 0; k <= T; ++k) cut_[k] = static_cast<double>(k) / static_cast<double>(T);
    }
    double total = 0;
    for (std::size_t t = 0; t < T; ++t) {
      if (!(busy[t] > 0) || !(busy[t] < 1e30)) return;
      total += busy[t];
    }
    std::vector<double> target(T + 1);
    target[0] = 0;
    target[T] = 1;
    std::size_t t = 0;
    double before = 0;  // work in parts [0, t)
    for (std::size_t k = 1; k < T; ++k) {
      const double want = total * static_cast<double>(k) / static_cast<double>(T);
      while (t + 1 < T && before + busy[t] < want) before += busy[t++];
      target[k] = cut_[t] + (cut_[t + 1] - cut_[t]) * std::clamp((want - before) / busy[t], 0.0, 1.0);
    }
    const double min_width = kMinShare / static_cast<double>(T);
    for (std::size_t k = 1; k < T; ++k) {
      const double moved = cut_[k] + 0.5 * (target[k] - cut_[k]);
      const double lo = cut_[k - 1] + min_width;
      const double hi = 1.0 - min_width * static_cast<double>(T - k);
      cut_[k] = std::clamp(moved, lo, std::max(lo, hi));
    }
  }

 private:
  static constexpr double kMinShare = 0.2;
  std::vector<double> cut_;
};
}  // namespace colony
