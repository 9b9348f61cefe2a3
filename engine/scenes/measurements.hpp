// What a run measures: the front, its roughness and speed, packing and overlap statistics.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/output/state_archive.hpp"

namespace colony {

// Strip: h(x), the highest point reached by any cell in bins of width d across the strip.
// Radial: R(theta), the largest distance from the origin in angular bins of arc length ~d.
struct FrontProfile {
  std::vector<double> height;  // um, one per bin (empty bins are left out)
  std::vector<double> coordinate;  // each height's bin centre: x (um), or the angle (rad, radial)
  bool polar = false;              // coordinate is an angle
  double mean = 0;             // <h> or mean radius, um
  double max = 0;              // largest h or R, um
  double roughness = 0;        // mean square deviation from the mean, um^2
  double width() const;        // sqrt(roughness), um
  void finish();               // computes mean, max, roughness from height
};

// Everything one metrics sample reports (also the names of /observables in the result file).
struct Metrics {
  std::int64_t step = 0;
  double time = 0;              // h
  std::int64_t cells = 0;       // alive (mobile + frozen), not counting dropped
  std::int64_t frozen_cells = 0;
  double biomass = 0;           // every cell ever made, including dropped ones, um^2
  double nutrient_consumed = 0; // cumulative, measured from the field, c um^2
  double front_position = 0;    // um
  double roughness = 0;         // um^2
  double width = 0;             // um
  double speed = 0;             // um/h, slope of front_position over the trailing window
  double max_overlap = 0;       // h/d
  double mean_overlap = 0;      // h/d
  double packing_fraction = 0;  // biomass per area behind the front
  double active_layer_width = 0;  // um: sum f(c_i) m_i / (f(c0) x front length)
  double dt = 0;                // h, last step
  double beta = 0;
};

// Least-squares slope of y against t, with its standard error.
struct LinearFit {
  double slope = 0, intercept = 0, slope_error = 0;
};
LinearFit fit_line(const std::vector<double>& t, const std::vector<double>& y);

// Mean of a time series' samples with the standard error of 4 block means (the samples are
// correlated; neighbouring blocks much less so). Empty: {0, 0}.
struct MeanError {
  double mean = 0, error = 0;
};
MeanError block_mean(const std::vector<double>& v);

// The front speed every model reports: the slope of the front position over a trailing window.
class TrailingSpeed {
 public:
  // Adds a sample and returns the slope over the samples no older than `window` (h).
  double add(double t, double x, double window);
  void save(StateWriter& w, const char* name) const;
  void load(StateReader& r, const char* name);

 private:
  std::vector<double> t_, x_;
};

}  // namespace colony
