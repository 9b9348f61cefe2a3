// One snapshot of a result file, as the pictures and the XDMF sidecar need it: the cells (2D or
// 1D), the nutrient field, the 1D profiles, and what the run spec says about the scene.
//
// Reads the current layout (colony_format 2, docs/ARCHITECTURE.md "Result file") and the one
// before it (no colony_format attribute: the nutrient field as one dataset per frame, no
// per-cell nutrient, growth rate or lineage), so older results still open.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "results/h5file.hpp"

namespace colony::results {

struct Field2D {
  int nx = 0, ny = 0;
  double x0 = 0, y0 = 0, spacing = 1;  // node (j, i) at (x0 + (i + 1/2) h, y0 + (j + 1/2) h), um
  std::vector<double> c;                // row-major (ny, nx)
  bool empty() const { return c.empty(); }
};

struct Profile1D {
  double spacing = 1;       // nodes at (i + 1/2) spacing, um
  std::vector<double> v;
};

struct Snapshot {
  std::int64_t step = 0;
  double time = 0;  // h
  int index = 0;    // frame number
  // Cells, in the file's order. y is empty in a 1D scene; nutrient, growth_rate and lineage are
  // empty in files that predate them.
  std::vector<double> x, y, ux, uy, length, nutrient, growth_rate;
  std::vector<std::int64_t> id, lineage;
  std::vector<std::uint8_t> frozen;
  Field2D field;                              // 2D agent scenes
  std::map<std::string, Profile1D> profiles;  // 1D scenes: c, rho (and v, p for continuum)
  std::size_t cells() const { return length.size(); }
};

// What a picture needs to know about the run (from /parameters).
struct RunInfo {
  std::string scene;       // strip2d, radial2d, vertical2d, agents1d, continuum1d-*
  int dimension = 2;       // 0: no cells (continuum)
  double diameter = 1;     // um
  double width = 0;        // strip2d's periodic width, um (0: not periodic)
  double c0 = 1;           // nutrient far from the colony
  double max_growth = 0;   // phi f(c0), 1/h (0: unknown)
  std::string status;      // running, successful, unstable, cancelled
  int format = 1;          // colony_format
};

class ResultFile {
 public:
  explicit ResultFile(const std::string& path);
  const RunInfo& info() const { return info_; }
  // Snapshots (frames of the cells; of the fields in a continuum scene), and their times (h).
  int frames() const { return static_cast<int>(times_.size()); }
  const std::vector<double>& times() const { return times_; }
  const std::vector<std::int64_t>& steps() const { return steps_; }
  // Throws std::out_of_range for a frame that is not there.
  Snapshot snapshot(int frame) const;
  // An observable's time series (empty if absent).
  std::vector<double> series_time(const std::string& name) const;
  std::vector<double> series(const std::string& name) const;
  const H5File& file() const { return h_; }

 private:
  H5File h_;
  RunInfo info_;
  std::vector<double> times_;
  std::vector<std::int64_t> steps_;
};

}  // namespace colony::results
