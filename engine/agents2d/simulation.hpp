// One simulated colony: the state, and the step that advances it.
//
// A step is a short list of named stages, each timed into `profile()`:
//   neighbours  rebuild the Verlet list when cells drifted past skin/2 (or were dropped)
//   contacts    Hertz forces and torques, overlap statistics
//   integrate   choose dt (fixed, or adaptive), move and turn the mobile cells
//   growth      sample c, take the uptake, grow; divide
//   nutrient    every nutrient_dt: implicit diffusion, move the window, freeze behind the front
// A state that becomes non-finite, or whose overlap passes numerics.max_overlap, ends the run
// with status Unstable and a message naming the bound and the time; nothing is integrated past it.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "engine/agents2d/frozen_archive.hpp"
#include "engine/agents2d/growth.hpp"
#include "engine/core/config.hpp"
#include "engine/core/model.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/mechanics/neighbour_list.hpp"
#include "engine/mechanics/stiff.hpp"
#include "engine/nutrient/nutrient_field.hpp"
#include "engine/scenes/measurements.hpp"
#include "engine/scenes/scene.hpp"

namespace colony {

struct StepProfile {
  // seconds; growth = uptake (sample c, take nutrient, grow) + division (divide, extend list)
  double neighbours = 0, contacts = 0, integrate = 0, growth = 0, nutrient = 0;
  double uptake = 0, division = 0;
  std::int64_t list_builds = 0;
  std::int64_t drift_checks = 0;  // exact drift computations (when the running bound tripped)
  double cell_steps = 0;  // sum over steps of the number of mobile (integrated) cells
  // adaptive_euler: steps whose dt was set by dt_max, by max_displacement, by the stability bound
  std::int64_t dt_by_max = 0, dt_by_displacement = 0, dt_by_stability = 0;
  std::int64_t wakes = 0;  // frozen cells woken by a harder push
  std::int64_t archived = 0, restored = 0;  // cells taken into the frozen archive, and back out
  // rkc2, ros2
  std::int64_t force_evals = 0;   // contact force evaluations (every method: one per step)
  std::int64_t rejected = 0;      // attempts rejected by the error test
  std::int64_t retries = 0;       // attempts redone for a list rebuild, a failed solve or an overlap
  std::int64_t stages = 0;        // rkc2: stages over accepted and rejected attempts
  std::int64_t cg_iterations = 0; // ros2
  std::int64_t rho_calibrations = 0, power_iterations = 0;  // rkc2: measured spectral radius
  // quasi-static nutrient: Newton iterations and linear-solver iterations over all solves
  std::int64_t steady_newton = 0, steady_linear = 0;
};

// Why each list build was made, in this attempt (like StepProfile's seconds, not part of a
// state, so that checkpoints keep their layout; without a resume they sum to list_builds): the
// first build and bookkeeping (cells dropped or frozen since the build, new numerics, edited
// cells), frozen cells woken, a step that would pass half the skin with no refresh to prevent
// it (the drift ahead leaves too little room: ahead; the list declined the refresh, for its
// limits on cells and pairs or a cell too long: declined; the archive's slack would not hold
// another: archive), and a stage that ran past half the skin with no refresh possible.
struct BuildCauses {
  std::int64_t bookkeeping = 0, wake = 0, ahead = 0, declined = 0, archive = 0, stage = 0;
  // The declined ones by the list's reason (NeighbourList::Decline): too many cells past the
  // threshold, too many re-referenced or pairs appended since the build, a cell too long.
  std::int64_t declined_batch = 0, declined_moved = 0, declined_pairs = 0, declined_length = 0;
};

class Simulation final : public Model {
 public:
  explicit Simulation(const RunConfig& config);

  // Advances one step; false when the run became unstable (see status(), message()).
  bool step() override;
  // The mechanics of one step only (neighbours, contacts, integrate; no growth, no nutrient,
  // time does not advance): what bench/ times as "the mechanics step".
  bool mechanics_step(double& dt);
  // Advances until time >= t_end (h) or instability; the last step lands on t_end exactly.
  bool advance_to(double t_end);

  Metrics measure() override;  // front, speed, overlaps, ... now

  const RunConfig& config() const override { return config_; }
  // Continue with other numerics (benchmarks, tests: the same colony under another method).
  void set_numerics(const Numerics& n);
  const Cells& cells() const { return cells_; }
  Cells& mutable_cells() { forces_current_ = false; mobile_stale_ = true; return cells_; }  // tests, benchmarks
  void invalidate_neighbours() { force_rebuild_ = true; forces_current_ = false; }  // after editing mutable_cells()
  const NutrientField& nutrient() const { return field_; }
  const HertzContacts& contacts() const { return contacts_; }
  const NeighbourList& neighbour_list() const { return list_; }
  const Scene& scene() const { return *scene_; }
  double time() const override { return time_; }
  std::int64_t steps() const override { return steps_; }
  // rkc2: the per-cell spectral radius estimate at the last step start (1/h), and the measured
  // radius over it (0 until measured): the stages are sized for 1.2 x their product.
  double spectral_radius_estimate() const { return rho_; }
  double measured_radius_ratio() const { return rho_ratio_; }
  // Every cell alive: the active ones (cells()) and the archived frozen interior (archive()).
  std::int64_t cell_count() const override { return static_cast<std::int64_t>(cells_.size() + archive_.size()); }
  const FrozenArchive& archive() const { return archive_; }
  double cell_steps() const override { return profile_.cell_steps; }
  void write_metadata(ResultWriter& w) const override;
  void save_state(StateWriter& w) const override;
  void load_state(StateReader& r) override;
  void write_snapshot(ResultWriter& w) const override;
  std::vector<std::pair<std::string, double>> timing() const override;
  double last_dt() const { return last_dt_; }
  // Every cell ever made: alive plus dropped behind a moving front (um^2).
  double biomass_total() const;
  double biomass_initial() const { return biomass_initial_; }
  double dropped_biomass() const { return dropped_biomass_; }
  // Nutrient the cells were granted, summed step by step (c um^2).
  double nutrient_taken() const { return nutrient_taken_; }
  const ContactStats& contact_stats() const { return stats_; }
  const StepProfile& profile() const { return profile_; }
  const BuildCauses& build_causes() const { return build_causes_; }
  // The mobile cells as the loops see them, and the frozen cells checked for waking (tests).
  const std::vector<std::uint32_t>& mobile_cells() { return mobile(); }
  const std::vector<std::uint32_t>& wake_candidates() { mobile(); return watch_; }

 private:
  // Every field a state holds, in order, for a StateWriter or a StateReader.
  template <class Archive>
  void state(Archive& a);
  enum class BuildCause { Bookkeeping, Wake, Ahead, Declined, Archive, Stage };
  void rebuild_neighbours(BuildCause cause);
  // Exact drifts, then, if the largest plus `ahead` passes half the skin, re-references the
  // cells past `threshold` (NeighbourList::refresh). False: the list needs a build.
  // `also`: cells to re-reference in any case (NeighbourList::refresh).
  // next_dt > 0 (the coming step's dt, h): look ahead per cell where the last step's moves are
  // known (step_move_), `ahead` being the common bound for the cells whose moves are not.
  bool refresh_neighbours(double threshold, double ahead, const std::vector<std::uint32_t>* also = nullptr,
                          double next_dt = 0);
  // Why refresh_neighbours last returned false: Ahead (the cells left would not hold a step
  // either), Archive (its slack) or Declined (by the list, for refresh_decline_).
  BuildCause refresh_failure_ = BuildCause::Ahead;
  NeighbourList::Decline refresh_decline_ = NeighbourList::Decline::None;
  // With an archive: the archive kept every mobile centre archive_slack_ (reach tiles - the
  // longest cell) from every archived one at the build, so no cell may come further than that
  // from its place then: a refresh that would let one (NeighbourList::refresh's reach_limit,
  // the cells' own moves since the build) is a build instead, which restores the tiles a cell
  // came near.
  double archive_slack_ = 0;
  std::vector<std::uint32_t> ran_far_;  // rkc2: the cells that ran past half the skin in a failed attempt
  Adhesion adhesion() const;
  void nutrient_update();
  bool steady_nutrient();  // the quasi-static solve (strip2d); false when it did not converge
  double choose_dt();
  void freeze_still_cells(double interval);
  // The mobile cells' indices (mobile_) and the frozen cells that can wake (watch_), taken
  // afresh from the frozen flags when something other than freezing and division changed them.
  void refresh_mobile();
  const std::vector<std::uint32_t>& mobile() {
    if (mobile_stale_) refresh_mobile();
    return mobile_;
  }
  void grow(double dt);
  // The stiff-stable steps (engine/mechanics/stiff_step.cpp): from the forces of the step start in
  // contacts_, advance by an error-controlled dt.
  bool stiff_step(double& dt);
  enum class Attempt { Done, ListInvalid, Failed };
  Attempt rkc_attempt(double dt, double& err);  // rkc2 or rkc1
  Attempt ros2_attempt(double dt, double& err);
  void save_start();    // pose, forces and mask of the step start (after start_forces())
  void start_forces();  // contact forces at the current pose, every non-frozen cell mobile
  void restore_start();
  // The step's vectors (Y, forces, friction) hold 3 entries per integrated cell, in the order
  // of integrated_: rkc2 integrates the mobile cells only (in the W = 500 um strip two thirds
  // of the cells are frozen, and its stage loops ran over all of them); ros2 takes every cell,
  // frozen ones as identity rows of its operator, which works on whole-colony vectors.
  // Sets the integrated cells to start + Y; false if the pose is not finite or some cell drifted
  // past skin / 2. max_drift_: the exact drift bound when `exact`, else possibly a looser one
  // (inner rkc2 stages: only the yes/no is used, and it is the same).
  bool set_pose(const Eigen::VectorXd& Y, bool exact = true);
  bool evaluate(Eigen::VectorXd& f);  // generalised forces at the current pose; false on overlap
  void compute_contacts();            // contacts_ at the current pose (counted, timed)
  double error_norm(const Eigen::VectorXd& e) const;
  double spectral_radius() const;
  // rkc2: the largest eigenvalue of the step's Jacobian (Z^-1 df/dy) over spectral_radius(), by
  // nonlinear power iteration at the start pose (as rkc.f estimates it); 0 if it failed.
  double measured_rho_ratio();

  // stiff-step state
  std::vector<double> x0_, y0_, ux0_, uy0_;
  std::vector<double> a0_;   // their axis half-lengths (l - d) / 2
  Eigen::VectorXd F0_;       // the start velocities Z^-1 f0 (save_start; rkc2, rkc1 and their power iteration)
  double start_drift_ = 0;   // the largest list drift bound of the moving cells at the start pose
  std::vector<std::uint8_t> fixed_;  // frozen at the step start
  std::vector<std::uint32_t> integrated_;  // cells the step's vectors hold, ascending
  Eigen::VectorXd f0_, z_;           // start forces, friction diagonal
  Eigen::VectorXd ya_, yb_, yc_, fa_, ka_, kb_, rhs_;
  ContactOperator op_;
  std::vector<RkcCoefficients> rkc_;  // by stage count
  std::size_t mobile_count_ = 0;
  // Cells with frozen == 0, ascending: the loops that only concern growing or moving cells
  // (growth, division, the freezing check, the steps' own updates) run over these, so that a
  // frozen interior (88% of the cells of radial2d at 1e6 cells) costs them nothing. Kept up to
  // date by freezing (removes) and division (appends daughters); refreshed after a list build
  // (which reorders), a wake, freezing behind the front, or an edit through mutable_cells().
  std::vector<std::uint32_t> mobile_;
  // Frozen cells that can wake: those with a listed pair (only a pair's overlap wakes a cell,
  // and pairs of two frozen cells are not listed), and every cell frozen since the build.
  std::vector<std::uint32_t> watch_;
  bool mobile_stale_ = true;
  // The contact forces in contacts_ are those of the current pose (a stiff step ended with an
  // evaluation there and nothing changed since): the next step need not recompute them.
  bool forces_current_ = false;
  // The last rkc2 attempt ended with a forces-only pass (growth was due after it): the next
  // step must start from a full pass even if growth turns out not to run.
  bool end_light_ = false;
  double drift_rate_ = 0;  // growth of the largest drift bound over the last step, um/h
  // The stiff methods' look-ahead per cell: how far each cell's end points moved in the last
  // accepted step (um; < 0: unknown, a mother since; empty after a build reorders), and that
  // step's dt (h). A cell is expected to move up to 2 x as far per step again: the list must
  // leave it that much room under skin / 2. One bound for all (the fastest cell's) made 2,533 of
  // 3,004 builds on a W = 2000 um strip.
  std::vector<double> step_move_;
  double step_move_dt_ = 0;
  bool ahead_ok_ = false;  // this step's per-cell look-ahead passed (stiff_step need not build)
  std::vector<double> own_threshold_;  // scratch: per-cell refresh thresholds
  double rho_ = 0;  // spectral radius estimate at the step start, 1/h
  // rkc2 takes rho_ x rho_ratio_ x kPowerSafety (at most rho_ / stability_safety) for its stages:
  // the per-cell estimate overstates the true radius (by ~1.8x in a growing strip), so its
  // ratio to the measured radius is measured every kRhoCalibrationSteps steps, and after a
  // rejected attempt. 0: not measured.
  double rho_ratio_ = 0;
  std::int64_t rho_calibrated_at_ = -1;
  double next_dt_ = 0;
  RunConfig config_;
  std::shared_ptr<const Scene> scene_;  // immutable: copies of a Simulation share it
  Cells cells_;
  FrozenArchive archive_;
  NutrientField field_;
  NeighbourList list_;
  HertzContacts contacts_;
  Growth growth_;
  ContactStats stats_;
  StepProfile profile_;
  std::vector<std::uint8_t> drop_;
  // rebuild_neighbours()'s scratch: which cells stay, their bin order, and the reorder's buffers.
  std::vector<std::uint8_t> keep_;
  std::vector<std::uint32_t> order_, order_key_, order_count_;
  Cells::ReorderScratch reorder_scratch_;
  std::size_t pending_drops_ = 0;
  std::size_t frozen_since_build_ = 0;
  FrontProfile front_;
  std::int64_t next_id_ = 0;
  std::int64_t steps_ = 0;
  double time_ = 0, last_dt_ = 0, last_nutrient_time_ = 0, last_growth_time_ = 0;
  // The time no step may cross: stop.time, or advance_to's target while it runs (so that the
  // mechanics state it returns is the one at that time, for every integrator; growth and the
  // nutrient keep their own clocks).
  double horizon_ = std::numeric_limits<double>::infinity();
  double step_limit() const { return time_ < config_.stop.time ? std::min(config_.stop.time, horizon_) : horizon_; }
  // Whether a step ending at t is followed by a nutrient update / by growth (step()).
  bool nutrient_due(double t) const;
  bool growth_due(double t) const;
  double biomass_initial_ = 0, dropped_biomass_ = 0, nutrient_taken_ = 0;
  double growth_rate_sum_ = 0;
  double max_drift_ = 0;  // largest drift bound of any cell since the last list build, um
  bool force_rebuild_ = true;
  BuildCause force_cause_ = BuildCause::Bookkeeping;  // why force_rebuild_ was set
  std::vector<std::uint32_t> woken_;                   // scratch: the cells a step start woke
  BuildCauses build_causes_;
  TrailingSpeed speed_;
  // quasi-static nutrient: the front's speed over the last frame_window h sets its frame
  TrailingSpeed frame_fit_;
  double frame_speed_ = 0;
  std::vector<NutrientField::Stencil> steady_stencils_;
  std::vector<double> steady_rate_;
  // Friction of each cell as a multiple of zeta, set at each step's start (empty: all 1;
  // vertical2d: Scene::free_drag).
  std::vector<double> drag_;
  std::vector<double> mother_bound_;  // trailing history for the speed fit
};

}  // namespace colony
