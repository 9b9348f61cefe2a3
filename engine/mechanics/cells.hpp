// Cell state in structure-of-arrays form: the few fields the step touches every time live in
// compact arrays; a cell's identity is its id, stable across division, freezing and reordering.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "engine/output/state_archive.hpp"

namespace colony {

// Biomass of a 2D spherocylinder of tip-to-tip length l and diameter d: its area (um^2).
inline double rod_area(double l, double d) {
  return d * (l - d) + 0.25 * std::numbers::pi * d * d;
}
// Inverse of rod_area: the length of a rod with biomass m.
inline double rod_length_from_area(double m, double d) {
  return d + (m - 0.25 * std::numbers::pi * d * d) / d;
}

// Some cells' poses and masses, read-only: what the measurements read of the cells kept out of
// the step (agents2d/frozen_archive.hpp). n = 0: none.
struct CellView {
  const double *x = nullptr, *y = nullptr, *ux = nullptr, *uy = nullptr, *length = nullptr, *mass = nullptr;
  std::size_t n = 0;
  double outer = 0;  // no cell's outline reaches further than this from (0, 0), um
};

struct Cells {
  // Hot: read or written every step.
  std::vector<double> x, y;        // centre, um
  std::vector<double> ux, uy;      // unit axis
  std::vector<double> length;      // tip to tip, um (>= d)
  std::vector<double> mass;        // biomass (area), um^2
  std::vector<double> div_length;  // length at which this cell divides, um
  std::vector<std::uint8_t> frozen;  // 1: an immobile obstacle, not integrated, not growing
  // Cold.
  std::vector<std::int64_t> id;
  std::vector<std::int64_t> lineage;  // id of the founding cell this one descends from
  // Freezing bookkeeping: pose at the last freeze check, and the cell's largest overlap (h/d)
  // when it was frozen (it wakes when pushed clearly harder than that).
  std::vector<double> check_x, check_y, check_ux, check_uy, frozen_overlap;

  std::size_t size() const { return x.size(); }
  CellView view() const {
    return {x.data(), y.data(), ux.data(), uy.data(), length.data(), mass.data(), x.size(), HUGE_VAL};
  }

  void add(double x_, double y_, double ux_, double uy_, double length_, double mass_,
           double div_length_, std::int64_t id_, std::int64_t lineage_ = -1) {
    x.push_back(x_); y.push_back(y_); ux.push_back(ux_); uy.push_back(uy_);
    length.push_back(length_); mass.push_back(mass_); div_length.push_back(div_length_);
    frozen.push_back(0); id.push_back(id_); lineage.push_back(lineage_ < 0 ? id_ : lineage_);
    check_x.push_back(x_); check_y.push_back(y_); check_ux.push_back(ux_); check_uy.push_back(uy_);
    frozen_overlap.push_back(0);
  }

  // New cell k is old cell perm[k]; old cells not listed are dropped. Each array is permuted
  // into the scratch and swapped with it, so that the scratch then holds the old buffer for the
  // next array: with the same scratch, a reorder after the first allocates nothing (fresh
  // buffers cost more in page faults and zeroing than the copies at 1e6 cells).
  struct ReorderScratch {
    std::vector<double> d[2];  // one per thread: the double arrays are split between two
    std::vector<std::uint8_t> u8;
    std::vector<std::int64_t> i64, i64b;
  };
  void reorder(const std::vector<std::uint32_t>& perm, ReorderScratch& scratch);
  // Every array, exactly (checkpoints).
  void save(StateWriter& w) const;
  void load(StateReader& r);
};

}  // namespace colony
