#include "engine/scenes/measurements.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace colony {

double FrontProfile::width() const { return std::sqrt(roughness); }

void FrontProfile::finish() {
  if (height.empty()) { mean = max = roughness = 0; return; }
  double s = 0;
  max = height[0];
  for (double h : height) { s += h; max = std::max(max, h); }
  mean = s / static_cast<double>(height.size());
  double q = 0;
  for (double h : height) q += (h - mean) * (h - mean);
  roughness = q / static_cast<double>(height.size());
}

MeanError block_mean(const std::vector<double>& v) {
  if (v.empty()) return {};
  const double m = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  const std::size_t nb = 4, per = std::max<std::size_t>(1, v.size() / nb);
  std::vector<double> blocks;
  for (std::size_t k = 0; k + per <= v.size() && blocks.size() < nb; k += per)
    blocks.push_back(std::accumulate(v.begin() + static_cast<long>(k), v.begin() + static_cast<long>(k + per), 0.0) /
                     static_cast<double>(per));
  double s2 = 0;
  for (double q : blocks) s2 += (q - m) * (q - m);
  const double err = blocks.size() > 1 ? std::sqrt(s2 / static_cast<double>(blocks.size() - 1) / static_cast<double>(blocks.size())) : 0.0;
  return {m, err};
}

LinearFit fit_line(const std::vector<double>& t, const std::vector<double>& y) {
  LinearFit f;
  const std::size_t n = std::min(t.size(), y.size());
  if (n < 2) return f;
  double mt = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) { mt += t[i]; my += y[i]; }
  mt /= n; my /= n;
  double stt = 0, sty = 0;
  for (std::size_t i = 0; i < n; ++i) { stt += (t[i] - mt) * (t[i] - mt); sty += (t[i] - mt) * (y[i] - my); }
  if (stt <= 0) return f;
  f.slope = sty / stt;
  f.intercept = my - f.slope * mt;
  if (n > 2) {
    double ss = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double r = y[i] - f.intercept - f.slope * t[i];
      ss += r * r;
    }
    f.slope_error = std::sqrt(ss / (n - 2) / stt);
  }
  return f;
}

double TrailingSpeed::add(double t, double x, double window) {
  t_.push_back(t);
  x_.push_back(x);
  std::size_t drop = 0;
  while (t_.size() - drop > 2 && t_[drop] < t - window * (1 + 1e-9)) ++drop;
  t_.erase(t_.begin(), t_.begin() + static_cast<std::ptrdiff_t>(drop));
  x_.erase(x_.begin(), x_.begin() + static_cast<std::ptrdiff_t>(drop));
  return fit_line(t_, x_).slope;
}

void TrailingSpeed::save(StateWriter& w, const char* name) const {
  w.put((std::string(name) + ".t").c_str(), t_);
  w.put((std::string(name) + ".x").c_str(), x_);
}

void TrailingSpeed::load(StateReader& r, const char* name) {
  r.get((std::string(name) + ".t").c_str(), t_);
  r.get((std::string(name) + ".x").c_str(), x_);
}

}  // namespace colony
