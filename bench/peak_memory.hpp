// Peak resident memory of this process, for the benchmarks' reports.
#pragma once

#include <sys/resource.h>

namespace colony::bench {

// Maximum resident set size so far, MiB.
inline double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

}  // namespace colony::bench
