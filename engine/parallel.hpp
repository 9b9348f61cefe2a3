// When to split a loop across threads. Below this many items the fork/join costs more than
// the loop (measured: radial2d from 1 to 1e4 cells ran 2x slower on 2 threads than on 1
// before loops this small were kept serial). Results never depend on it: every parallel loop
// is deterministic for any thread count.
#pragma once

#include <cstddef>

namespace colony {
inline constexpr std::size_t kParallelMinItems = 4096;
}
