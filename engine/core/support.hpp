// Small helpers every model shares: a wall clock for the timings, printf-style messages.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace colony {

// Seconds on a steady clock (only differences mean anything).
inline double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// printf-style formatting into a std::string (status messages; truncated at 320 characters).
template <class... A>
std::string format(const char* f, A... a) {
  char buf[320];
  std::snprintf(buf, sizeof buf, f, a...);
  return buf;
}

}  // namespace colony
