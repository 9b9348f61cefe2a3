// Verlet neighbour list with a skin, built from a cell grid in O(N).
//
// The list holds every pair whose axis segments were closer than d + skin when it was built
// (pairs of two frozen cells excepted: they exert no force that moves anything). It stays valid
// while every cell's current axis lies within skin/2 of the axis it had at the build (its
// "reference segment"): the capsule of radius skin/2 around a segment is convex, so checking the
// two end points bounds every point of the axis. Growth (tips extend) counts as drift, and so
// does division: a daughter lies inside its mother's axis and inherits the mother's reference
// segment and pairs, so divisions do not force a rebuild (add_daughters).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "engine/output/state_archive.hpp"

#include "engine/mechanics/cells.hpp"

namespace colony {

// A grid of square-ish bins over the cells (x periodic or not), as build() lays it out.
struct NeighbourGrid {
  double x0 = 0, y0 = 0, bin_x = 1, bin_y = 1;
  int nx = 1, ny = 1;
  bool periodic = false;

  int bx(double x) const {
    int b = static_cast<int>(std::floor((x - x0) / bin_x));
    if (periodic) { b %= nx; if (b < 0) b += nx; }
    return b < 0 ? 0 : b >= nx ? nx - 1 : b;
  }
  int by(double y) const {
    const int b = static_cast<int>(std::floor((y - y0) / bin_y));
    return b < 0 ? 0 : b >= ny ? ny - 1 : b;
  }
};

class NeighbourList {
 public:
  // period_x > 0: the x direction is periodic with that period (um). bin: grid bin size (um),
  // raised to the longest cell + skin if smaller; pass the one spatial_order used. range: the
  // reach of forces beyond contact (adhesion): pairs closer than d + range + skin are listed,
  // so every pair within d + range stays listed until a cell drifts past skin / 2.
  void build(const Cells& cells, double period_x, double diameter, double skin, double bin = 0,
             double range = 0);

  // Largest distance of a mobile cell's end points from its reference segment (um), computed
  // exactly. The step uses the cheaper running bound below; tests check bound >= exact.
  double max_drift(const Cells& cells) const;

  // Cheap upper bound of cell i's drift (um): its drift at a base pose plus how far its end
  // points can have moved since, |r - r_b| + a |u - u_b| + |a - a_b| (triangle inequality).
  // Unlike a sum of |v| dt it does not grow for a cell that jitters in place.
  double drift_bound(const Cells& c, std::size_t i) const {
    const double a = 0.5 * (c.length[i] - diameter_);
    return bound_from(base_[i], c.x[i] - bx_[i], c.y[i] - by_[i], c.ux[i] - bux_[i], c.uy[i] - buy_[i], a, ba_[i]);
  }
  // The bound from its parts: the base drift, the moves of the centre (dx, dy) and of the axis
  // (du, dv) since the base pose, and the half-length a now and then (ba).
  static double bound_from(double base, double dx, double dy, double du, double dv, double a, double ba) {
    return base + std::sqrt(dx * dx + dy * dy) + a * std::sqrt(du * du + dv * dv) + std::fabs(a - ba);
  }
  // How far a cell's end points can move when its centre moves by (dx, dy) and its axis turns
  // as rkc2 turns it, u = (u0 + theta u0_perp) / sqrt(1 + theta^2), at a fixed half-length a:
  // |u - u0| <= |theta|. Added to bound_from at the start pose, it bounds bound_from after.
  static double turn_move_bound(double dx, double dy, double theta, double a) {
    return std::sqrt(dx * dx + dy * dy) + a * std::fabs(theta);
  }
  // The same bound's data as raw arrays, for loops that compute it for many cells at once
  // (rkc2's stage poses, with bound_from), a = (length - diameter) / 2.
  struct DriftBase {
    const double *base, *bx, *by, *bux, *buy, *ba;
    double diameter;
  };
  DriftBase drift_base() const {
    return {base_.data(), bx_.data(), by_.data(), bux_.data(), buy_.data(), ba_.data(), diameter_};
  }
  bool needs_rebuild(double max_drift_bound) const { return max_drift_bound > 0.5 * skin_; }
  // Makes every mobile cell's base its exact drift at its current pose; returns the largest.
  double tighten(const Cells& cells);

  // Each (mother, daughter): the daughter (a new index) was split off the mother, which keeps
  // its index. Copies the mother's pairs and reference segment to the daughter and pairs the
  // two. Both daughters lie on the mother's axis, so their drift is at most the mother's
  // (mother_bound[k], taken before the division) plus `turn_bound`, how far turning them by
  // the division angle noise can move their end points (um).
  void add_daughters(const std::vector<std::pair<std::uint32_t, std::uint32_t>>& divisions,
                     const Cells& cells, const std::vector<double>& mother_bound, double turn_bound);

  // Re-references the mobile cells whose drift (base_, exact after tighten) exceeds `threshold`
  // (um) at their current pose, and appends every pair those cells lack with a cell whose
  // reference lies within d + skin (+ range) of it, so that the list stays valid while every
  // cell keeps within skin / 2 of its own reference: a partial rebuild for the few cells that
  // moved fastest, between full builds. The pairs already listed stay (a pair now far apart
  // only costs its evaluation). Returns false, and changes nothing, when a full build is the
  // better or the only way: more than max_cells cells past the threshold, too many cells or
  // pairs added since the build, a cell longer than the build's bins allow, or no build yet.
  // On success `largest` is the largest drift bound left. `also`: mobile cells to re-reference
  // whatever their drift (the ones that ran past half the skin in an attempt thrown away).
  //
  // `reach_limit`: how far from its reference at the build a cell may come before the next
  // build or refresh (um). Each re-reference moves a cell's reference by at most its drift
  // then, so reference_drift(i) (the sum of those drifts since the build, a daughter's its
  // mother's) bounds how far cell i's reference lies from its reference at the build, and
  // reference_drift(i) + skin / 2 how far the cell can come. A refresh that would take that
  // past reach_limit for any mobile cell is declined (Decline::Reach): the frozen archive
  // keeps every archived cell beyond contact of any mobile cell only so far (its slack).
  //
  // `per_cell` (may be null): cell i's own threshold in place of `threshold`, for i below its
  // size (Simulation's look-ahead: room under skin / 2 for each cell's own next step).
  bool refresh(const Cells& cells, double threshold, std::size_t max_cells, double& largest,
               const std::vector<std::uint32_t>* also = nullptr,
               double reach_limit = std::numeric_limits<double>::infinity(),
               const std::vector<double>* per_cell = nullptr);
  // Why the last refresh() that returned false declined: no build yet or a list of another
  // colony, more cells past the threshold than max_cells, too many cells re-referenced or
  // pairs appended since the build, a cell longer than the build's bins (or not finite), or
  // a cell's reference that would pass reach_limit.
  enum class Decline { None, NotBuilt, Batch, Moved, Pairs, Length, Reach };
  Decline declined() const { return decline_; }
  // How far cell i's reference may lie from its reference at the last build (um), see refresh.
  double reference_drift(std::size_t i) const { return ref_drift_[i]; }
  std::int64_t refreshes() const { return refreshes_; }
  std::int64_t refreshed_cells() const { return refreshed_cells_; }

  std::size_t pairs() const { return i_.size(); }
  // Pairs [0, built_pairs()) come from the last build, in ascending first() (the force pass
  // splits them between threads by first cell); later ones were appended by add_daughters.
  // For the built ones, cell c's entries are cell_entries()[cell_start()[c] ..
  // cell_start()[c+1]), each 2 p + side (side 0: c is first() of pair p, 1: second()), in
  // ascending p: the force gather walks them per cell, in parallel and in pair order.
  std::size_t built_pairs() const { return built_; }
  const std::vector<std::uint32_t>& cell_start() const { return csr_start_; }
  const std::vector<std::uint32_t>& cell_entries() const { return csr_entry_; }
  const std::vector<std::uint32_t>& first() const { return i_; }
  const std::vector<std::uint32_t>& second() const { return j_; }
  std::int64_t builds() const { return builds_; }
  // Builds whose pairs had to be sorted by first cell (the cells were not in this grid's bin order).
  std::int64_t sorted_builds() const { return sorts_; }
  double skin() const { return skin_; }
  // The list as it stands, exactly, with the build's grid that refresh() searches (checkpoints:
  // a list rebuilt at the same pose would not be this one).
  void save(StateWriter& w) const;
  void load(StateReader& r);

 private:
  template <class Archive>
  void state(Archive& a);
  std::vector<std::uint32_t> i_, j_;
  // Reference end points per cell (r -+ a u at the build), um.
  std::vector<double> ref_x0_, ref_y0_, ref_x1_, ref_y1_;
  void rebase(const Cells& c, std::size_t i, double base);
  std::vector<double> base_, bx_, by_, bux_, buy_, ba_;  // drift at a base pose, and that pose
  std::vector<double> ref_drift_;  // bound of each reference's distance from the build's (refresh)
  Decline decline_ = Decline::None;
  std::size_t built_ = 0;
  std::vector<std::uint32_t> csr_start_, csr_entry_;
  double skin_ = 0;
  double diameter_ = 1;
  std::int64_t builds_ = 0, sorts_ = 0, refreshes_ = 0, refreshed_cells_ = 0;
  // The last build's grid, kept for refresh(): its bins hold the cells by their reference
  // centres at the build (scratch_start_, scratch_members_, scratch_key_). Cells re-referenced
  // since, and daughters, are "moved": listed in moved_ with the bin of their reference now
  // (ref_bin_), and skipped where the build's bins still hold them.
  NeighbourGrid bins_;
  struct Ref { double x = 0, y = 0, ux = 1, uy = 0, a = 0; };  // a reference segment: centre, axis, half-length
  Ref ref(std::size_t k) const;
  bool bins_ready_ = false;
  double period_x_ = 0, range_ = 0;
  std::size_t built_cells_ = 0;                 // cells at the build (the bins' members)
  std::vector<std::uint32_t> ref_bin_;          // bin of each moved cell's reference centre
  std::vector<std::uint8_t> moved_flag_;        // 1: the cell is in moved_
  std::vector<std::uint32_t> moved_;
  std::vector<std::int32_t> batch_slot_;        // scratch for refresh (-1 between calls)
  std::vector<std::uint8_t> also_flag_;         // scratch for refresh (0 between calls)
  std::vector<std::uint64_t> moved_by_bin_;     // scratch: (bin << 32 | cell) of the moved cells, sorted
  std::vector<std::uint64_t> partners_;         // scratch: (slot << 32 | partner) of the batch's listed pairs
  std::vector<std::vector<std::uint32_t>> part_i_, part_j_;  // build(): the pairs of thread t > 0's rows
  std::vector<std::size_t> scratch_row_cut_;                // build(): where each thread's rows begin
  // build()'s bins: per bin the first member and first mobile member, the members by bin, the
  // mobile ones' positions among them, each cell's bin, and a fill cursor per bin (scratch).
  std::vector<std::uint32_t> scratch_start_, scratch_mstart_, scratch_members_, scratch_mpos_, scratch_key_,
      scratch_fill_;
  std::vector<std::int32_t> daughter_of_;                  // scratch for add_daughters (-1 between calls)
  std::vector<std::uint32_t> mother_pairs_;                // scratch for add_daughters
};

// Into perm, a permutation that orders cells by grid bin (row-major, bin size `bin` um), keeping
// only cells with keep[i] != 0. Applied before a build, it keeps neighbours close in memory. The
// per-cell bins and per-bin counts go to scratch the caller keeps (nothing allocated once they
// have grown to the colony's size).
void spatial_order(const Cells& cells, double period_x, double bin, const std::vector<std::uint8_t>& keep,
                   std::vector<std::uint32_t>& perm, std::vector<std::uint32_t>& key_scratch,
                   std::vector<std::uint32_t>& count_scratch);

}  // namespace colony
