// Hertzian rod-rod contacts: F = E d^(1/2) h^(3/2) along the line of closest approach.
//
// Each pair in the neighbour list is evaluated once into per-pair buffers (a loop with no
// scatter, so it vectorises and splits across threads freely), then gathered per cell. The
// gather gives each thread a fixed range of cells and adds a cell's pair terms in pair order,
// so the sums are bit-identical for any thread count, without atomics. A thread evaluates its
// pairs in chunks and sums each cell as soon as its pairs are done, while they are in cache.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/core/parallel.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/geometry.hpp"
#include "engine/mechanics/neighbour_list.hpp"

namespace colony {

struct ContactStats {
  double max_overlap = 0;     // largest h/d over touching pairs
  double sum_overlap = 0;     // sum of h/d over touching pairs (filled by overlap_stats())
  std::int64_t contacts = 0;  // touching pairs (filled by overlap_stats())
  double mean_overlap() const { return contacts > 0 ? sum_overlap / contacts : 0.0; }
};

// Force on cell i from a flat wall y = y_wall below it (strip2d's backing), Hertz law, acting
// at the lowest point of the axis (blended to the centre as the rod turns horizontal).
struct Wall {
  bool enabled = false;
  double y = 0;  // um
};

// vertical2d: constant attractive forces within `range` of contact (our choice; the paper gives
// no form): `cell` pulls two rods together along the line of closest approach while the gap
// between their surfaces is below range (and through any overlap); `substrate` pulls a rod's
// lowest point down onto the wall the same way. Zero by default.
struct Adhesion {
  double cell = 0, substrate = 0;  // Pa um^2
  double range = 0;                // um
};

class HertzContacts {
 public:
  // Fills fx, fy (force, Pa um^2), torque (Pa um^3) and stiffness (sum over contacts of
  // dF/dh, Pa um) for every cell. period_x > 0 for a periodic x direction. Returns the
  // largest overlap only; the full statistics of the same evaluation cost one more pass.
  ContactStats compute(const Cells& cells, const NeighbourList& list, double period_x,
                       double E, double diameter, const Wall& wall, const Adhesion& adhesion = {});
  // Of the last full pass, or forces-only pass with_overlaps; throws std::logic_error when a
  // forces-only pass without overlaps has gathered the near pairs again since.
  ContactStats overlap_stats() const;
  // With forces_only set (rkc2's inner stages), compute() fills fx, fy and torque of the
  // non-frozen cells only, and the returned largest overlap; everything else (stiffness,
  // rotational_stiffness, max_overlap, the frozen cells' forces, overlap_stats()) is left as
  // the last full evaluation made it. 1.3x cheaper than a full pass on a strip with two
  // thirds of its cells frozen (docs/BENCHMARKS.md).
  bool forces_only = false;
  // With forces_only and with_overlaps, the pass also fills max_overlap of the non-frozen cells
  // and the per-pair overlaps that overlap_stats() sums (rkc2's last stage when growth follows:
  // the freezing check and the metrics read them before the next full pass). The same values as
  // a full pass: a pair left out of the near pairs does not touch.
  bool with_overlaps = false;
  // A forces-only pass evaluates only the pairs whose exact gap was below near_skin (um) when
  // they were last marked (at the last full pass, or since), while no cell's axis has moved more
  // than near_skin / 2 since. A pair left
  // out then has h = 0 (the exact segment distance falls by at most what the two axes moved, and
  // the blended one is never shorter), so the forces are the same as the whole list's. When a
  // few cells have moved more, their pairs outside the near ones are evaluated too; those that
  // touch (or pull) join the near pairs, which are gathered again. Only when such cells or their
  // pairs are many (1 in 16 cells, 1 in 8 pairs) are the near pairs marked again, at the pass's
  // own pose. Full passes take the near pairs too, marked at their pose first (unless
  // keep_jacobian: ros2's operator reads every listed pair): the marks are the exact distances
  // of every listed pair, without forces, and the force terms (and their per-pair buffers) are
  // the near pairs' only, a quarter of the list in a radial colony at 1e6 cells (622,546 of
  // 2,493,547 pairs, bench_snapshot). 0: off (the default; Simulation turns it on for rkc2 and
  // rkc1, whose inner stages are forces-only passes).
  double near_skin = 0;
  // Passes on the near pairs (full ones not counted); forces-only passes that marked them again
  // (near_skin > 0) or took the whole list's forces (near_skin = 0).
  std::int64_t near_passes = 0, far_passes = 0;
  // Of the near passes, those made although some cell had moved past near_skin / 2 (its pairs
  // outside the near ones were evaluated and found apart).
  std::int64_t moved_cell_checks = 0;
  // Pairs outside the near ones found touching (or pulling) in those checks: they joined the
  // near pairs (rather than the pass taking the whole list). The near passes after add them as
  // a patch (apply_joined): their terms, and their cells' sums again in pair order, so that
  // the near pairs need not be gathered again for a few pairs (at 1e7 cells ~4 joins a step
  // had made the gathers 15% of the run); past kMaxJoined, or for a pass with_overlaps (whose
  // per-pair overlaps overlap_stats() sums), or with a wall, they are gathered again.
  std::int64_t near_joined = 0;
  std::int64_t near_gathers = 0;  // times the near pairs were gathered (after a full pass or past a patch)
  // Wall time of compute() by kind of pass (s): full passes (with marking the near pairs),
  // forces-only passes on the near pairs (with marking them again when they no longer hold),
  // forces-only passes on the whole list; the gathers of the near pairs, in whichever pass, also
  // in near_gather_seconds.
  double full_seconds = 0, near_seconds = 0, far_seconds = 0, near_gather_seconds = 0;
  std::size_t near_pairs() const { return near_ready_ && !near_stale_ ? near_i_.size() : 0; }

  std::vector<double> fx, fy, torque, stiffness;
  // Per cell, an estimate of d(torque)/d(angle) from the blends of the contact model (near-
  // parallel pairs, a near-horizontal rod on the wall), Pa um^3: the stiffest mode of a loaded
  // dense packing, which sum(dF/dh) does not see.
  std::vector<double> rotational_stiffness;
  std::vector<double> max_overlap;  // per cell, largest h/d over its listed pairs

  // With keep_jacobian set, compute() also keeps what the Gauss-Newton contact Hessian needs
  // (engine/mechanics/stiff.hpp): per pair the unit normal n (from second to first), the lever arms
  // lever_i = s (u_i x n) and lever_j = t (u_j x n), and k = dF/dh (pair_stiffness()); per cell
  // the wall's k and lever (s u_x). The generalised force of pair p is F (n, lever_i) on its
  // first cell and -F (n, lever_j) on its second. Also per pair the gap, distance - diameter
  // (um, < 0 when touching).
  bool keep_jacobian = false;
  // sin^2 of the near-parallel blend angle (engine/mechanics/geometry.hpp). The list is built on the
  // exact distance, which no blend shortens, so it holds every pair for any blend.
  double parallel_blend_sin2 = kParallelBlendSin2;
  std::vector<double> pair_nx, pair_ny, pair_lever_i, pair_lever_j, pair_gap;
  std::vector<double> wall_k, wall_lever;
  const std::vector<double>& pair_stiffness() const { return pk_; }

  // How each kind of pass splits its pairs between threads: full passes, forces-only passes on
  // the near pairs and on the whole list. Each moves after every pass towards equal busy time per
  // thread; the forces do not depend on it (public so that a test can force a split).
  AdaptiveSplit split_full, split_near, split_all;

 private:
  // A list of pairs as the force pass reads it: pairs [0, built) ascend in pi and have per-cell
  // entries (NeighbourList::cell_entries()) for cells [0, nb); pairs [built, np) follow.
  struct PairView {
    const std::uint32_t* pi;
    const std::uint32_t* pj;
    std::size_t np, built;
    const std::uint32_t* start;
    const std::uint32_t* entry;
    std::size_t nb;
  };
  // kOverlap (forces-only passes only): per-pair overlaps into *light_h, per-cell max_overlap.
  // light_h (a full pass may give it too): where the per-pair overlaps go, else ph_. whole: the
  // list `list` is the near part of, for skip_idle's test and the idle cells' appended pairs
  // (null: `list` itself).
  // mobile (forces-only passes; may be null): the non-frozen cells, ascending, so that the
  // per-cell loops need not visit the frozen ones. skip_idle (full passes): the cells without
  // built pairs already have zero sums (HertzContacts::compute says when).
  template <bool kFull, bool kOverlap>
  ContactStats evaluate(const Cells& cells, const PairView& list, double period_x, double E, double diameter,
                        const Wall& wall, const Adhesion& adhesion, std::vector<double>* light_h,
                        AdaptiveSplit& split, const std::vector<std::uint32_t>* mobile,
                        bool skip_idle = false, const PairView* whole = nullptr);
  ContactStats light_pass(const Cells& cells, const PairView& list, double period_x, double E, double diameter,
                          const Wall& wall, const Adhesion& adhesion, std::vector<double>& overlaps,
                          AdaptiveSplit& split, const std::vector<std::uint32_t>* mobile);
  void mark_near(const Cells& cells);
  // The near marks of every pair of `all` at this pose (exact distances, no forces), the pose
  // copy (mark_near) and the near pairs gathered: what a full pass on the near pairs, or a
  // forces-only one whose marks no longer hold, starts from.
  void remark(const Cells& cells, const PairView& all, double period_x, double diameter);
  void gather_near(const PairView& all);
  // After a forces-only pass on the near pairs (not with_overlaps: that one gathers them): the
  // joined pairs' terms, and the forces and torques of their mobile cells again, near and
  // joined terms together in pair order (built pairs, then those appended since the build), as
  // a pass on the near pairs gathered with them gives; returns the joined pairs' largest h/d.
  double apply_joined(const Cells& cells, const PairView& all, double period_x, double E, double diameter,
                      const Adhesion& adhesion);
  // The largest drift bound of a mobile cell since the last full pass; flags in ref_fast_ the
  // cells past `limit`, and counts them in `past`.
  double moved_since_full(const Cells& cells, double limit, std::size_t& past);
  // Whether the near pairs give the whole list's forces at this pose: every cell moved at most
  // near_skin / 2 since the full pass, or the pairs outside the near ones of the cells that
  // moved more do not touch here (evaluated to see).
  bool moved_cells_apart(const Cells& cells, const PairView& all, double period_x, double E, double diameter,
                         const Adhesion& adhesion);
  std::vector<double> pfx_, pfy_, pt_, pk_, ph_, pr_;
  std::vector<std::uint8_t> pnear_;  // per pair, at the last full pass: exact gap < near_skin
  std::vector<std::uint32_t> near_i_, near_j_, near_start_, near_entry_;
  std::vector<std::uint32_t> slot_;         // per pair at gather_near: how many near pairs precede it
  std::vector<std::uint32_t> mobile_slot_;  // per cell at mark_near: how many mobile cells precede it
  std::size_t near_np_ = 0;                 // pairs in the list at gather_near
  std::vector<double> near_h_;              // per near pair: overlap h/d (a pass with_overlaps)
  bool stats_near_ = false;                 // overlap_stats() reads near_h_ (else ph_)
  std::int64_t stats_gather_ = -1;          // near_gathers when near_h_ was written
  std::size_t near_built_ = 0, near_cells_ = 0;
  double near_reach_ = 0, near_skin_ = 0;  // what the marks were made with
  std::vector<std::uint8_t> near_frozen_;  // the frozen flags then
  bool near_ready_ = false, near_stale_ = false;
  std::vector<std::uint32_t> ref_cell_;  // mobile cells at the last full pass, and their pose
  std::vector<double> ref_x_, ref_y_, ref_ux_, ref_uy_, ref_len_;
  std::int64_t full_list_builds_ = -1;  // list.builds() at the last full pass
  std::size_t full_pairs_ = 0;          // list.pairs() then
  // The list (and its build) on which the cells without pairs have zero sums.
  const NeighbourList* idle_list_ = nullptr;
  std::int64_t idle_builds_ = -1;
  std::size_t idle_built_ = 0, idle_nb_ = 0;
  double frozen_wall_hmax_ = 0;         // largest wall overlap of a frozen cell, at the last full pass
  std::vector<double> busy_;  // per thread, in the last pass: seconds of its own share of the work
  std::vector<std::vector<std::uint32_t>> deferred_;  // per thread, in a pass: cells summed after the barrier
  std::vector<std::uint8_t> fast_;            // per cell, in moved_cells_apart: moved past near_skin / 2
  std::vector<std::uint32_t> fast_cells_;     // those cells
  std::vector<std::uint8_t> ref_fast_;        // per ref_cell_: moved past the limit (moved_since_full)
  std::vector<std::uint32_t> extra_i_, extra_j_, extra_p_;  // their pairs outside the near ones
  std::vector<double> efx_, efy_, et_, eh_;       // and what those pairs give
  // Pairs joined since the near pairs were gathered (indices into the whole list, ascending),
  // their cells, and what the pairs give in a pass.
  static constexpr std::size_t kMaxJoined = 4096;
  std::vector<std::uint32_t> joined_p_, joined_i_, joined_j_, joined_cells_;
  std::vector<std::uint8_t> joined_flag_;  // per cell: in joined_cells_ (0 between calls)
  std::vector<double> jfx_, jfy_, jt_, jh_;
  struct JoinTerm {
    std::uint64_t order;  // cell << 33 | appended << 32 | place among the cell's terms
    std::uint32_t at;     // near slot, or index among the joined pairs
    std::uint8_t joined, second;
  };
  std::vector<JoinTerm> terms_;  // scratch for apply_joined
  bool patch_ok_ = false;  // this pass may patch: no wall, not with_overlaps
};

}  // namespace colony
