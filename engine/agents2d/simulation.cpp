#include "engine/agents2d/simulation.hpp"
#include "engine/core/parallel.hpp"

#include "engine/core/support.hpp"
#include "engine/output/h5_writer.hpp"

#include <algorithm>
#include <limits>
#include <cmath>
#include <type_traits>

namespace colony {

namespace {
constexpr double kStabilityRateFactor = 4.0;
// quasi-static nutrient: the front speed that sets its frame is fitted over this many 1 / phi
// (0.05 h at phi = 10 / h); each solve stops when Newton changes c by less than this x c0.
constexpr double kFrameWindowGrowths = 0.5;
constexpr double kSteadyTolerance = 1e-6;

struct StageTimer {
  double& acc;
  double t0 = wall_seconds();
  ~StageTimer() { acc += wall_seconds() - t0; }
};

// rkc2's and rkc1's inner stages evaluate only the pairs within this gap of touching at the last full pass
// (HertzContacts::near_skin; the forces are the same for any value). The pass used to fall back
// to the whole list whenever any cell had moved past near_skin / 2, which at 0.2 d happened in
// 16% of the passes (W = 200 um), so 0.4 d was the default. Since the pairs of such cells are
// checked instead (HertzContacts::moved_cells_apart), the narrower skin pays: on strip2d W = 500
// um to 0.8 h the near-pair passes cost 14.0-14.8 s at 0.2 d against 16.8-18.2 s at 0.4 d (0.1-0.15
// d: no better, and more fallbacks), with 48% of the listed pairs against 62%. rkc1's steps are
// ~1.8x longer, so more cells pass near_skin / 2 within one: at 0.2 d a quarter of its passes fell
// back to the whole list (strip2d W = 60 um, 3 h), at 0.3 d 4%, at 0.4 d 0.3% (docs/NUMERICS.md).
// Since full passes take the near pairs too (0d7a383), a pass whose marks lapsed marks them again
// and gathers them, and the wider skin's fewer lapses pay for its more pairs: radial2d to 2e5
// cells 55.2-56.6 s at 0.4 d against 59.6-59.9 s at 0.3 d (56.9 s at 0.5 d, 57.5 s at 0.6 d,
// 60.6 s at 0.25 d, 61.4 s at 0.2 d; the same trajectory each time).
double near_skin(const Numerics& n, const PhysicsParams& p) {
  if (n.integrator == IntegratorKind::Rkc2) return 0.2 * p.diameter;
  if (n.integrator == IntegratorKind::Rkc1) return 0.4 * p.diameter;
  return 0.0;
}
}  // namespace

Simulation::Simulation(const RunConfig& config)
    : config_(config), scene_(make_scene(config)), archive_(scene_->archive_tile()) {
  scene_->initial_cells(cells_, next_id_);
  scene_->initial_field(field_, cells_);
  for (double m : cells_.mass) biomass_initial_ += m;
  front_ = scene_->measure_front(cells_, archive_.view());
  last_dt_ = config_.numerics.dt;
  contacts_.keep_jacobian = config_.numerics.integrator == IntegratorKind::Ros2;
  contacts_.near_skin = near_skin(config_.numerics, config_.physics);
  const double sb = config_.physics.parallel_blend_sine;
  contacts_.parallel_blend_sin2 = sb * sb;
}

void Simulation::set_numerics(const Numerics& n) {
  config_.numerics = n;
  contacts_.keep_jacobian = n.integrator == IntegratorKind::Ros2;
  contacts_.near_skin = near_skin(n, config_.physics);
  forces_current_ = false;
  force_rebuild_ = true;  // the skin may have changed
  next_dt_ = 0;
  drift_rate_ = 0;
}

Adhesion Simulation::adhesion() const {
  const PhysicsParams& p = config_.physics;
  if (config_.scene != SceneKind::Vertical2D) return {};
  return {p.cell_adhesion, p.substrate_adhesion, p.adhesion_range};
}

double Simulation::biomass_total() const {
  double m = dropped_biomass_;
  for (double v : cells_.mass) m += v;
  return m + archive_.mass_sum();
}

void Simulation::rebuild_neighbours(BuildCause cause) {
  StageTimer timer{profile_.neighbours};
  switch (cause) {
    case BuildCause::Bookkeeping: ++build_causes_.bookkeeping; break;
    case BuildCause::Wake: ++build_causes_.wake; break;
    case BuildCause::Ahead: ++build_causes_.ahead; break;
    case BuildCause::Declined:
      ++build_causes_.declined;
      switch (refresh_decline_) {
        case NeighbourList::Decline::Batch: ++build_causes_.declined_batch; break;
        case NeighbourList::Decline::Moved: ++build_causes_.declined_moved; break;
        case NeighbourList::Decline::Pairs: ++build_causes_.declined_pairs; break;
        case NeighbourList::Decline::Length: ++build_causes_.declined_length; break;
        default: break;
      }
      break;
    case BuildCause::Archive: ++build_causes_.archive; break;
    case BuildCause::Stage: ++build_causes_.stage; break;
  }
  const PhysicsParams& p = config_.physics;
  const double period = scene_->period_x();
  std::vector<std::uint8_t>& keep = keep_;
  keep.assign(cells_.size(), 1);
  if (pending_drops_ > 0) {
    drop_.resize(cells_.size(), 0);  // cells born since the marking are kept
    for (std::size_t i = 0; i < cells_.size(); ++i)
      if (drop_[i]) { keep[i] = 0; dropped_biomass_ += cells_.mass[i]; }
  }
  pending_drops_ = 0;
  drop_.clear();
  // Reorder by grid bin (memory locality), dropping what is marked.
  double longest = p.l_max() * (1 + p.division_noise);
  for (double l : cells_.length) longest = std::max(longest, l);
  // The build's own bin (it adds the adhesion range): the order must be the build's bin order.
  double bin = longest + config_.numerics.skin + adhesion().range;
  if (archive_.enabled()) {
    // The frozen interior in and out of the archive, before the build (the list never holds
    // an archived cell): the restored ones are appended, the archived ones left out here.
    const std::size_t before = cells_.size();
    const FrozenArchive::Update u = archive_.update(cells_, keep, p, config_.seed, bin);
    profile_.archived += static_cast<std::int64_t>(u.archived);
    profile_.restored += static_cast<std::int64_t>(u.restored);
    for (std::size_t i = before; i < cells_.size(); ++i) longest = std::max(longest, cells_.length[i]);
    bin = longest + config_.numerics.skin + adhesion().range;
    archive_slack_ = archive_.reach(bin) * archive_.tile() - longest;
  }
  spatial_order(cells_, period, bin, keep, order_, order_key_, order_count_);
  cells_.reorder(order_, reorder_scratch_);
  if (period > 0) {
    for (double& x : cells_.x) x -= period * std::floor(x / period);
  }
  list_.build(cells_, period, p.diameter, config_.numerics.skin, bin, adhesion().range);
  forces_current_ = false;  // reordered
  step_move_.clear();       // reordered too
  max_drift_ = 0;
  frozen_since_build_ = 0;
  ++profile_.list_builds;
  force_rebuild_ = false;
  force_cause_ = BuildCause::Bookkeeping;
  mobile_stale_ = true;  // reordered
}

bool Simulation::refresh_neighbours(double threshold, double ahead, const std::vector<std::uint32_t>* also,
                                    double next_dt) {
  StageTimer timer{profile_.neighbours};
  const double half_skin = 0.5 * config_.numerics.skin;
  max_drift_ = list_.tighten(cells_);
  ++profile_.drift_checks;
  const bool forced = also && !also->empty();
  if (max_drift_ + ahead <= half_skin && !forced) return true;
  // The look-ahead per cell, where the last step's moves are known: each cell needs room for
  // its own next step (a cell born since, or a mother, for the fastest cell's), and a refresh
  // re-references the cells without it, each under its own threshold.
  const std::vector<double>* per_cell = nullptr;
  if (next_dt > 0 && !step_move_.empty() && step_move_dt_ > 0) {
    const std::size_t n = cells_.size(), known = std::min(n, step_move_.size());
    own_threshold_.resize(known);
    double worst = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (cells_.frozen[i]) continue;
      const double own = i < known && step_move_[i] >= 0 ? 2.0 * step_move_[i] / step_move_dt_ * next_dt : ahead;
      // No floor (the common bound's is 0.2 of the half skin): a fast cell is re-referenced if
      // that is what leaves it room for its step.
      if (i < known) own_threshold_[i] = std::max(0.0, std::min(0.5 * half_skin, half_skin - own));
      worst = std::max(worst, list_.drift_bound(cells_, i) + own);
    }
    if (worst <= half_skin && !forced) { ahead_ok_ = true; return true; }
    // A cell that would not hold its step even re-referenced (its own move past the half skin)
    // is re-referenced all the same: a build would not hold it either (the step's stages check
    // it, and a retry cuts the step).
    per_cell = &own_threshold_;
  } else {
    // When a few cells moved most of that far, re-reference only them (their missing pairs are
    // appended) and keep the list: on a W = 500 um strip the list was rebuilt when, of ~12,000
    // mobile cells, ~0.2 had drifted past 0.4 of the skin and ~20 past a quarter of it.
    refresh_failure_ = BuildCause::Ahead;
    if (threshold + ahead > half_skin) return false;  // the cells left would not hold a step either
  }
  double left = 0;
  const std::size_t pairs = list_.pairs();
  const double reach_limit = archive_.size() > 0 ? archive_slack_ - half_skin : std::numeric_limits<double>::infinity();
  if (!list_.refresh(cells_, threshold, std::max<std::size_t>(64, mobile_.size() / 16), left, also, reach_limit,
                     per_cell)) {
    refresh_decline_ = list_.declined();
    refresh_failure_ = refresh_decline_ == NeighbourList::Decline::Reach ? BuildCause::Archive : BuildCause::Declined;
    return false;
  }
  max_drift_ = left;
  if (per_cell) ahead_ok_ = true;  // every cell kept has room for its own step, the others are fresh
  if (list_.pairs() != pairs) {
    forces_current_ = false;
    mobile_stale_ = true;  // a frozen cell with a new pair can now be pushed awake
  }
  return true;
}

void Simulation::refresh_mobile() {
  const std::size_t n = cells_.size();
  const std::vector<std::uint32_t>& start = list_.cell_start();
  const std::size_t built = start.empty() ? 0 : start.size() - 1;
  // Pairs appended since the build (daughters') can be a cell's only ones.
  std::vector<std::uint8_t> appended;
  if (list_.pairs() > list_.built_pairs()) {
    appended.assign(n, 0);
    for (std::size_t p = list_.built_pairs(); p < list_.pairs(); ++p) {
      if (list_.first()[p] < n) appended[list_.first()[p]] = 1;
      if (list_.second()[p] < n) appended[list_.second()[p]] = 1;
    }
  }
  mobile_.clear();
  watch_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    if (!cells_.frozen[i]) mobile_.push_back(static_cast<std::uint32_t>(i));
    else if (i >= built || start[i + 1] > start[i] || (!appended.empty() && appended[i]))
      watch_.push_back(static_cast<std::uint32_t>(i));
  }
  mobile_stale_ = false;
}

double Simulation::choose_dt() {
  const Numerics& n = config_.numerics;
  if (n.integrator == IntegratorKind::ExplicitEuler) return n.dt;
  const PhysicsParams& p = config_.physics;
  const std::size_t N = cells_.size();
  double vmax = 0, lmax = 0;
  const double d = p.diameter;
  const std::uint8_t* __restrict frozen = cells_.frozen.data();
  const double* __restrict len = cells_.length.data();
  const double* __restrict fx = contacts_.fx.data();
  const double* __restrict fy = contacts_.fy.data();
  const double* __restrict tq = contacts_.torque.data();
  const double* __restrict stiff = contacts_.stiffness.data();
  const double* __restrict rot = contacts_.rotational_stiffness.data();
  const double zeta = p.zeta;
  const double* __restrict drag = drag_.empty() ? nullptr : drag_.data();
  // Over every cell while most are mobile (selects, so that the loop vectorises), else over the
  // mobile ones; both terms are >= 0, so a frozen cell contributes 0 either way.
  const std::vector<std::uint32_t>& mob = mobile();
  const bool dense = 2 * mob.size() > N;
  const std::size_t count = dense ? N : mob.size();
  const std::uint32_t* __restrict at = mob.data();
#pragma omp parallel for simd reduction(max : vmax, lmax) schedule(static) if (count >= kParallelMinItems)
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t i = dense ? k : at[k];
    const double l = len[i];
    const double mob = 1.0 / (zeta * l * (drag ? drag[i] : 1.0));
    const double v = std::sqrt(fx[i] * fx[i] + fy[i] * fy[i]) * mob;
    const double w = 12.0 * std::fabs(tq[i]) * mob / (l * l);
    // Estimate of the largest rate of the linearised contact dynamics: 2 sum(k) / (zeta l) is
    // the graph-Laplacian bound for translation (exact for the alternating mode of a chain);
    // rotation at the contact adds up to the same again. docs/MODEL_NOTES.md. And the rotation
    // of loaded near-parallel pairs, stiff through the contact model's blend: 12 k_rot / (zeta
    // l^3); without it the step sat past that mode's limit and the front ran 2.5% fast
    // (docs/NUMERICS.md).
    const bool fr = frozen[i] != 0;
    vmax = std::max(vmax, fr ? 0.0 : v + w * 0.5 * (l - d));
    const double rate = std::max(kStabilityRateFactor * stiff[i] * mob, 12.0 * rot[i] * mob / (l * l));
    lmax = std::max(lmax, fr ? 0.0 : rate);
  }
  const double by_disp = vmax > 0 ? n.max_displacement / vmax : n.dt_max;
  const double by_stab = lmax > 0 ? n.stability_safety * 2.0 / lmax : n.dt_max;
  if (n.dt_max <= std::min(by_disp, by_stab)) { ++profile_.dt_by_max; return n.dt_max; }
  if (by_disp <= by_stab) { ++profile_.dt_by_displacement; return by_disp; }
  ++profile_.dt_by_stability;
  return by_stab;
}

bool Simulation::step() {
  double dt = 0;
  const double limit = step_limit();
  if (!mechanics_step(dt)) return false;
  // A step cut to land on the limit lands on it exactly (time_ + (limit - time_) can miss it by
  // an ulp when time_ < limit / 2).
  // Past stop.time the limit is the horizon, infinite outside advance_to: no landing then (the
  // test below holds for an infinite limit, and set the clock to infinity).
  time_ = std::isfinite(limit) && std::fabs(time_ + dt - limit) <= 4 * std::numeric_limits<double>::epsilon() * limit
              ? limit
              : time_ + dt;
  last_dt_ = dt;
  ++steps_;

  // Growth and the nutrient run on their own, slower clocks over the mechanics steps.
  // A nutrient update always comes with growth (growth_due includes it).
  const bool nutrient = nutrient_due(time_);
  if (growth_due(time_)) grow(time_ - last_growth_time_);
  if (nutrient) nutrient_update();
  return true;
}

bool Simulation::nutrient_due(double t) const {
  const bool at_end = t >= config_.stop.time * (1 - 1e-12);
  return t - last_nutrient_time_ >= config_.numerics.nutrient_dt * (1 - 1e-12) || at_end;
}

bool Simulation::growth_due(double t) const {
  return nutrient_due(t) || t - last_growth_time_ >= config_.numerics.growth_dt * (1 - 1e-12);
}

bool Simulation::mechanics_step(double& dt) {
  if (status() != RunStatus::Running) return false;
  const PhysicsParams& p = config_.physics;
  const double period = scene_->period_x();

  // The list must hold until the step ends: rkc2 looks a step ahead (the drift its last step
  // made, as stiff_step checks it), the fixed-step methods check after each step.
  const Numerics& nu = config_.numerics;
  const double half_skin = 0.5 * nu.skin;
  const bool stiff = nu.integrator == IntegratorKind::Rkc2 || nu.integrator == IntegratorKind::Rkc1 ||
                     nu.integrator == IntegratorKind::Ros2;
  const double step_dt = std::min(next_dt_ > 0 ? next_dt_ : nu.dt, nu.dt_max);
  const double ahead = stiff ? 1.2 * drift_rate_ * step_dt : 0.0;
  ahead_ok_ = false;
  // The cells past half their allowance, or past what leaves room for the next step if that is
  // less, are re-referenced; a build when even that would leave under a fifth.
  if (!force_rebuild_ && max_drift_ + ahead > half_skin &&
      !refresh_neighbours(std::max(0.2 * half_skin, std::min(0.5 * half_skin, half_skin - ahead)), ahead, nullptr,
                          stiff ? step_dt : 0.0)) {
    force_rebuild_ = true;
    force_cause_ = refresh_failure_;
  }
  if (force_rebuild_) rebuild_neighbours(force_cause_);
  else if (list_.needs_rebuild(max_drift_)) rebuild_neighbours(BuildCause::Ahead);

  if (!forces_current_) {
    StageTimer timer{profile_.contacts};
    stats_ = contacts_.compute(cells_, list_, period, p.E, p.diameter, scene_->wall(), adhesion());
    ++profile_.force_evals;
  }
  forces_current_ = false;
  if (!(stats_.max_overlap <= config_.numerics.max_overlap))
    return fail(format("max overlap h/d = %.4g exceeds numerics.max_overlap = %.4g at t = %.6g h (step %lld)",
                    stats_.max_overlap, config_.numerics.max_overlap, time_,
                    static_cast<long long>(steps_)));

  if (!scene_->free_drag(cells_, drag_)) drag_.clear();
  const IntegratorKind kind = config_.numerics.integrator;
  if (kind == IntegratorKind::Rkc2 || kind == IntegratorKind::Rkc1 || kind == IntegratorKind::Ros2)
    return stiff_step(dt);

  {
    StageTimer timer{profile_.integrate};
    dt = choose_dt();
    const double stop = step_limit();
    if (time_ < stop && time_ + dt > stop) dt = stop - time_;
    const std::size_t N = cells_.size();
    const double zeta = p.zeta;
    int bad = 0;
    int woke = 0;
    std::int64_t moving = 0;
    double dmax = 0;
    const double wake = config_.numerics.wake_overlap;
    // Branch-free (selects) so that it vectorises: frozen cells keep their pose bit for bit.
    double* __restrict x = cells_.x.data();
    double* __restrict y = cells_.y.data();
    double* __restrict ux = cells_.ux.data();
    double* __restrict uy = cells_.uy.data();
    std::uint8_t* __restrict frozen = cells_.frozen.data();
    const double* __restrict len = cells_.length.data();
    const double* __restrict fx = contacts_.fx.data();
    const double* __restrict fy = contacts_.fy.data();
    const double* __restrict tq = contacts_.torque.data();
    const double* __restrict hov = contacts_.max_overlap.data();
    const double* __restrict hfrozen = cells_.frozen_overlap.data();
    const double* __restrict drag = drag_.empty() ? nullptr : drag_.data();
    // While most cells are mobile, over every cell (kDense); else over the mobile ones, and the
    // frozen ones that can wake after them. The same result either way.
    const std::vector<std::uint32_t>& mob = mobile();
    const std::uint32_t* __restrict at = mob.data();
    auto update = [&]<bool kDense>(std::size_t count) {
#pragma omp parallel for simd reduction(| : bad) reduction(+ : woke, moving) reduction(max : dmax) schedule(static) if (count >= kParallelMinItems)
    for (std::size_t k = 0; k < count; ++k) {
      const std::size_t i = kDense ? k : at[k];
      const bool fr = frozen[i] != 0;
      // Pushed clearly harder than when it was frozen: it takes part again from the next step.
      const bool wakes = kDense && fr && hov[i] > hfrozen[i] + wake;
      woke += wakes ? 1 : 0;
      frozen[i] = (fr && !wakes) ? 1 : 0;
      moving += fr ? 0 : 1;
      const double l = len[i];
      const double mob = dt / (zeta * l * (drag ? drag[i] : 1.0));
      const double nx = x[i] + fx[i] * mob, ny = y[i] + fy[i] * mob;
      const double dth = 12.0 * tq[i] * mob / (l * l);
      // Rotate the axis by dth (first order) and renormalise.
      const double ax = ux[i] - dth * uy[i];
      const double ay = uy[i] + dth * ux[i];
      const double inv = 1.0 / std::sqrt(ax * ax + ay * ay);
      x[i] = fr ? x[i] : nx;
      y[i] = fr ? y[i] : ny;
      ux[i] = fr ? ux[i] : ax * inv;
      uy[i] = fr ? uy[i] : ay * inv;
      dmax = std::max(dmax, fr ? 0.0 : list_.drift_bound(cells_, i));
      bad |= (!fr && !(std::isfinite(nx) && std::isfinite(ny) && std::isfinite(inv))) ? 1 : 0;
    }
    };
    if (2 * mob.size() > N) {
      update.template operator()<true>(N);
    } else {
      update.template operator()<false>(mob.size());
      for (const std::uint32_t i : watch_)
        if (frozen[i] && hov[i] > hfrozen[i] + wake) { frozen[i] = 0; ++woke; }
    }
    const bool finite = bad == 0;
    profile_.cell_steps += static_cast<double>(moving);
    max_drift_ = dmax;  // a fresh bound for every mobile cell
    if (woke > 0) {
      force_rebuild_ = true;  // its pairs with other frozen cells are not in the list
      force_cause_ = BuildCause::Wake;
      mobile_stale_ = true;
      profile_.wakes += woke;
    }
    if (!finite)
      return fail(format("non-finite cell state after a step of dt = %.4g h at t = %.6g h (step %lld)",
                      dt, time_, static_cast<long long>(steps_)));
  }

  return true;
}

void Simulation::nutrient_update() {
  StageTimer timer{profile_.nutrient};
  forces_current_ = false;  // freezing changes which cells move
  const double interval = time_ - last_nutrient_time_;
  if (config_.numerics.quasi_static_nutrient) {
    if (!steady_nutrient()) return;
  } else {
    field_.diffuse(interval);
  }
  last_nutrient_time_ = time_;
  front_ = scene_->measure_front(cells_, archive_.view());
  if (config_.numerics.quasi_static_nutrient)  // the frame of the next solve
    frame_speed_ = std::max(0.0, frame_fit_.add(time_, front_.mean, kFrameWindowGrowths / config_.physics.phi));
  scene_->follow_front(field_, front_);
  std::size_t frozen_behind = 0;
  pending_drops_ = scene_->freeze_behind(cells_, front_, drop_, frozen_behind);
  if (frozen_behind > 0) mobile_stale_ = true;
  if (config_.numerics.freeze) freeze_still_cells(interval);
  // Dropping renumbers cells: do it with the next list build, or force one once it pays.
  if (pending_drops_ > std::max<std::size_t>(64, cells_.size() / 20)) force_rebuild_ = true;
}

bool Simulation::steady_nutrient() {
  const PhysicsParams& p = config_.physics;
  const std::size_t n = cells_.size();
  steady_stencils_.resize(n);
  steady_rate_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool eats = !cells_.frozen[i];
    if (eats) steady_stencils_[i] = field_.cell_stencil(cells_.x[i], cells_.y[i], cells_.ux[i], cells_.uy[i], cells_.length[i]);
    steady_rate_[i] = eats ? p.k * cells_.mass[i] : 0.0;
  }
  const NutrientField::SteadySolve r =
      field_.solve_steady(steady_stencils_, steady_rate_, p.c_half, frame_speed_, kSteadyTolerance);
  profile_.steady_newton += r.newton_iterations;
  profile_.steady_linear += r.linear_iterations;
  if (!r.converged)
    return fail(format("the quasi-static nutrient solve did not converge at t = %.6g h (step %lld): the last of %d Newton "
                       "updates changed c by %.3g c0 (numerics.nutrient_model = \"time_stepped\" always works)",
                       time_, static_cast<long long>(steps_), r.newton_iterations, r.last_update));
  return true;
}

void Simulation::freeze_still_cells(double interval) {
  const PhysicsParams& p = config_.physics;
  const Numerics& n = config_.numerics;
  const double f_limit = n.freeze_growth * p.monod(p.c0);
  const double move_limit = n.freeze_speed * interval;
  const std::vector<double>& c = growth_.c_at_cell();
  const std::size_t N = std::min(cells_.size(), c.size());
  std::size_t newly = 0;
  mobile();  // fresh
  std::size_t kept = 0;
  for (std::size_t k = 0; k < mobile_.size(); ++k) {
    const std::size_t i = mobile_[k];
    if (i >= N) { mobile_[kept++] = mobile_[k]; continue; }  // born since the growth step
    const double a = 0.5 * (cells_.length[i] - p.diameter);
    const double moved = std::hypot(cells_.x[i] - cells_.check_x[i], cells_.y[i] - cells_.check_y[i]) +
                         a * std::hypot(cells_.ux[i] - cells_.check_ux[i], cells_.uy[i] - cells_.check_uy[i]);
    if (p.monod(c[i]) < f_limit && moved < move_limit && i < contacts_.max_overlap.size()) {
      cells_.frozen[i] = 1;
      cells_.frozen_overlap[i] = contacts_.max_overlap[i];
      watch_.push_back(static_cast<std::uint32_t>(i));
      ++newly;
    } else {
      mobile_[kept++] = mobile_[k];
    }
    cells_.check_x[i] = cells_.x[i]; cells_.check_y[i] = cells_.y[i];
    cells_.check_ux[i] = cells_.ux[i]; cells_.check_uy[i] = cells_.uy[i];
  }
  mobile_.resize(kept);
  frozen_since_build_ += newly;
  // Frozen pairs leave the list at the next build: force one once that is worth it.
  if (frozen_since_build_ > std::max<std::size_t>(256, cells_.size() / 10)) force_rebuild_ = true;
}

void Simulation::grow(double dt) {
  const PhysicsParams& p = config_.physics;
  forces_current_ = false;
  {
    StageTimer timer{profile_.growth};
    const double t_up = wall_seconds();
    mobile();  // fresh
    const GrowthStep g = growth_.grow(cells_, field_, p, dt, &mobile_);
    last_growth_time_ = time_;
    const double t_div = wall_seconds();
    profile_.uptake += t_div - t_up;
    nutrient_taken_ += g.nutrient_taken;
    growth_rate_sum_ = g.growth_rate_sum;
    max_drift_ += g.max_tip_growth;  // until the next step recomputes it
    // Drift bounds of the cells about to divide (divide() takes them in index order).
    mother_bound_.clear();
    for (const std::uint32_t i : mobile_)
      if (cells_.length[i] >= cells_.div_length[i]) mother_bound_.push_back(list_.drift_bound(cells_, i));
    const auto divisions = growth_.divide(cells_, p, config_.seed, next_id_, &mobile_);
    // A daughter's end points turn by at most its half-length times the angle noise.
    const double turn = 0.5 * p.l_max() * (1 + p.division_noise) * p.division_angle_noise;
    list_.add_daughters(divisions, cells_, mother_bound_, turn);
    for (const auto& md : divisions)  // a mother springs off her daughter: its last step says nothing
      if (md.first < step_move_.size()) step_move_[md.first] = -1;
    for (double b : mother_bound_) max_drift_ = std::max(max_drift_, b + turn);
    profile_.division += wall_seconds() - t_div;
  }
}

bool Simulation::advance_to(double t_end) {
  // Steps are cut to land on t_end (an adaptive step would otherwise pass it by up to a step,
  // and a state compared "at t_end" would be the state at some later time).
  horizon_ = t_end;
  bool ok = true;
  while (ok && time_ < t_end * (1 - 1e-14)) ok = step();
  horizon_ = std::numeric_limits<double>::infinity();
  return ok;
}

Metrics Simulation::measure() {
  const PhysicsParams& p = config_.physics;
  Metrics m;
  m.step = steps_;
  m.time = time_;
  m.cells = cell_count();
  for (auto f : cells_.frozen) m.frozen_cells += f;
  m.frozen_cells += static_cast<std::int64_t>(archive_.size());
  m.biomass = biomass_total();
  m.nutrient_consumed = field_.consumed();
  front_ = scene_->measure_front(cells_, archive_.view());
  m.front_position = front_.mean;
  m.roughness = front_.roughness;
  m.width = front_.width();
  // Speed: slope over the trailing window of samples (the last 10 metrics intervals).
  m.speed = speed_.add(time_, front_.mean, 10 * config_.output.metrics_interval);
  const ContactStats full = contacts_.overlap_stats();
  m.max_overlap = stats_.max_overlap;
  m.mean_overlap = full.mean_overlap();
  m.packing_fraction = scene_->packing_fraction(cells_, archive_.view(), front_);
  m.active_layer_width = growth_rate_sum_ / (p.monod(p.c0) * scene_->front_length(front_));
  m.dt = last_dt_;
  m.beta = p.beta();
  return m;
}

}  // namespace colony

namespace colony {

void Simulation::write_metadata(ResultWriter& w) const { w.write_metadata(config_, scene_->period_x()); }

void Simulation::write_snapshot(ResultWriter& w) const {
  // The active cells, then the archived ones, block by block (a 1e7-cell colony is never
  // copied whole). The nutrient at each cell as the uptake samples it, and the growth rate it
  // gives (0 for a frozen cell, which does not grow).
  const PhysicsParams& p = config_.physics;
  const std::size_t active = cells_.size();
  const CellView arch = archive_.view();
  w.append_cells(steps_, time_, active + arch.n, 2, scene_->period_x(),
                 [&](std::size_t begin, std::size_t end, ResultWriter::CellBlock& b) {
    const std::size_t k = end - begin;
    for (auto* v : {&b.x, &b.y, &b.ux, &b.uy, &b.length, &b.nutrient, &b.growth_rate}) v->resize(k);
    b.id.resize(k);
    b.lineage.resize(k);
    b.frozen.resize(k);
#pragma omp parallel for schedule(static) if (k >= kParallelMinItems)
    for (std::size_t j = 0; j < k; ++j) {
      const std::size_t i = begin + j;
      const bool live = i < active;
      const std::size_t a = live ? i : i - active;
      b.x[j] = live ? cells_.x[a] : arch.x[a];
      b.y[j] = live ? cells_.y[a] : arch.y[a];
      b.ux[j] = live ? cells_.ux[a] : arch.ux[a];
      b.uy[j] = live ? cells_.uy[a] : arch.uy[a];
      b.length[j] = live ? cells_.length[a] : arch.length[a];
      b.id[j] = live ? cells_.id[a] : archive_.id()[a];
      b.lineage[j] = live ? cells_.lineage[a] : archive_.lineage()[a];
      b.frozen[j] = live ? cells_.frozen[a] : 1;
      b.nutrient[j] = field_.sample(field_.cell_stencil(b.x[j], b.y[j], b.ux[j], b.uy[j], b.length[j]));
      b.growth_rate[j] = b.frozen[j] ? 0.0 : p.phi * p.monod(b.nutrient[j]);
    }
  });
  w.append_front_profile(steps_, time_, scene_->measure_front(cells_, archive_.view()));
  if (config_.output.nutrient_snapshots) w.append_nutrient(steps_, time_, field_);
}

std::vector<std::pair<std::string, double>> Simulation::timing() const {
  const StepProfile& pr = profile_;
  return {{"neighbour_seconds", pr.neighbours},
          {"contact_seconds", pr.contacts},
          {"integrate_seconds", pr.integrate},
          {"growth_seconds", pr.growth},
          {"nutrient_seconds", pr.nutrient},
          {"list_builds", static_cast<double>(pr.list_builds)},
          {"list_builds_bookkeeping", static_cast<double>(build_causes_.bookkeeping)},
          {"list_builds_wake", static_cast<double>(build_causes_.wake)},
          {"list_builds_ahead", static_cast<double>(build_causes_.ahead)},
          {"list_builds_declined", static_cast<double>(build_causes_.declined)},
          {"list_builds_declined_batch", static_cast<double>(build_causes_.declined_batch)},
          {"list_builds_declined_moved", static_cast<double>(build_causes_.declined_moved)},
          {"list_builds_declined_pairs", static_cast<double>(build_causes_.declined_pairs)},
          {"list_builds_declined_length", static_cast<double>(build_causes_.declined_length)},
          {"list_builds_archive", static_cast<double>(build_causes_.archive)},
          {"list_builds_stage", static_cast<double>(build_causes_.stage)},
          {"list_refreshes", static_cast<double>(list_.refreshes())},
          {"list_refreshed_cells", static_cast<double>(list_.refreshed_cells())},
          {"force_evaluations", static_cast<double>(pr.force_evals)},
          {"near_pair_evaluations", static_cast<double>(contacts_.near_passes)},
          {"all_pair_light_evaluations", static_cast<double>(contacts_.far_passes)},
          {"near_pairs_joined", static_cast<double>(contacts_.near_joined)},
          {"near_gathers", static_cast<double>(contacts_.near_gathers)},
          {"full_pass_seconds", contacts_.full_seconds},
          {"near_pass_seconds", contacts_.near_seconds},
          {"near_gather_seconds", contacts_.near_gather_seconds},
          {"all_pair_light_seconds", contacts_.far_seconds},
          {"rejected_steps", static_cast<double>(pr.rejected)},
          {"retried_steps", static_cast<double>(pr.retries)},
          {"rkc_stages", static_cast<double>(pr.stages)},
          {"cg_iterations", static_cast<double>(pr.cg_iterations)},
          {"rho_calibrations", static_cast<double>(pr.rho_calibrations)},
          {"power_iterations", static_cast<double>(pr.power_iterations)},
          {"steady_newton_iterations", static_cast<double>(pr.steady_newton)},
          {"steady_linear_iterations", static_cast<double>(pr.steady_linear)},
          {"wakes", static_cast<double>(pr.wakes)},
          {"archived_cells", static_cast<double>(archive_.size())},
          {"archive_taken_cells", static_cast<double>(pr.archived)},
          {"archive_restored_cells", static_cast<double>(pr.restored)}};
}

// The state a checkpoint holds (docs/ARCHITECTURE.md, "Checkpoints"): what the next step reads.
// Left out, and rebuilt identically: the contact forces (the next step evaluates them in full:
// forces_current_ is not kept), the stiff step's start buffers (save_start), the growth's
// per-cell scratch, the scene (immutable) and every build's own scratch.
// Every field a state holds, in order, for a StateWriter or a StateReader.
template <class Archive>
void Simulation::state(Archive& a) {
  constexpr bool saving = std::is_same_v<Archive, StateWriter>;
  auto part = [&](auto& obj) {
    if constexpr (saving) obj.save(a);
    else obj.load(a);
  };
  auto fit = [&](TrailingSpeed& f, const char* name) {
    if constexpr (saving) f.save(a, name);
    else f.load(a, name);
  };
  part(cells_);
  part(archive_);
  part(list_);
  part(field_);
  fit(speed_, "speed");
  fit(frame_fit_, "frame_fit");
  a.io("frame_speed", frame_speed_);
  a.io("next_id", next_id_);
  a.io("steps", steps_);
  a.io("time", time_);
  a.io("last_dt", last_dt_);
  a.io("last_nutrient_time", last_nutrient_time_);
  a.io("last_growth_time", last_growth_time_);
  a.io("dropped_biomass", dropped_biomass_);
  a.io("nutrient_taken", nutrient_taken_);
  a.io("growth_rate_sum", growth_rate_sum_);
  a.io("max_drift", max_drift_);
  a.io("archive_slack", archive_slack_);
  a.io("force_rebuild", force_rebuild_);
  a.io("frozen_since_build", frozen_since_build_);
  a.io("pending_drops", pending_drops_);
  a.io("drop", drop_);
  a.io("mobile", mobile_);
  a.io("mobile_stale", mobile_stale_);
  a.io("watch", watch_);
  a.io("next_dt", next_dt_);
  a.io("drift_rate", drift_rate_);
  a.io("step_move", step_move_);
  a.io("step_move_dt", step_move_dt_);
  a.io("rho_ratio", rho_ratio_);
  a.io("rho_calibrated_at", rho_calibrated_at_);
  a.io("stats", stats_);
  // Its counters go on in /timing; its seconds are wall time, not state (a state is the same
  // bit for bit however long its steps took): they count from zero in each attempt.
  if constexpr (saving) {
    StepProfile p = state_without_work_counts_ ? StepProfile{} : profile_;
    p.neighbours = p.contacts = p.integrate = p.growth = p.nutrient = p.uptake = p.division = 0;
    a.io("profile", p);
  } else {
    a.io("profile", profile_);
  }
  auto count = [&](const char* name, std::int64_t& v) {
    if constexpr (saving) a.io(name, state_without_work_counts_ ? std::int64_t{0} : v);
    else a.io(name, v);
  };
  count("near_passes", contacts_.near_passes);
  count("far_passes", contacts_.far_passes);
  count("near_joined", contacts_.near_joined);
  count("near_gathers", contacts_.near_gathers);
}

void Simulation::save_state(StateWriter& w) const {
  w.put("model", static_cast<std::int32_t>(config_.scene));
  const_cast<Simulation&>(*this).state(w);  // the writer only reads
}

void Simulation::load_state(StateReader& r) {
  std::int32_t model = -1;
  r.get("model", model);
  if (model != static_cast<std::int32_t>(config_.scene))
    throw StateError(std::string("checkpoint state: of another scene than ") + scene_name(config_.scene));
  // A fresh contact model (its caches keyed on list builds must not match), evaluated in full
  // at the next step: the same forces, bit for bit, as the ones an uninterrupted run reuses.
  HertzContacts fresh;
  fresh.keep_jacobian = contacts_.keep_jacobian;
  fresh.near_skin = contacts_.near_skin;
  fresh.parallel_blend_sin2 = contacts_.parallel_blend_sin2;
  contacts_ = std::move(fresh);
  state(r);
  r.done();
  forces_current_ = false;
  end_light_ = false;
  horizon_ = std::numeric_limits<double>::infinity();
  front_ = scene_->measure_front(cells_, archive_.view());
}

}  // namespace colony
