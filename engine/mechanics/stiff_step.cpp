// The error-controlled stiff-stable mechanics steps of Simulation: rkc2 and ros2
// (engine/mechanics/stiff.hpp for the methods, docs/NUMERICS.md for how they compare).
//
// A step starts from the forces of the start pose (computed by mechanics_step) and tries a
// dt; the attempt is redone when
//   - a stage pose drifted past skin / 2 of the neighbour list (pairs may be missing): the
//     list is rebuilt at the start pose and the same dt tried again (halved if the list was
//     already fresh);
//   - a stage overlap passed numerics.max_overlap, a stage was non-finite, or a linear solve
//     did not converge: dt / 4;
//   - the error estimate exceeded the tolerance: the usual controller, dt x 0.9 err^(-1/(q+1)).
// A step that cannot be made larger than 1e-12 h ends the run Unstable with the reason.
#include "engine/agents2d/simulation.hpp"
#include "engine/core/parallel.hpp"

#include <algorithm>
#include <cmath>

#include "engine/core/support.hpp"

namespace colony {

namespace {
constexpr double kStabilityRateFactor = 4.0;  // as in Simulation::choose_dt
constexpr double kGamma = 1.0 + 0.70710678118654752440;  // ros2
constexpr double kMinDt = 1e-12;                             // h
constexpr double kNearContactOverlap = 0.01;                 // ros2: h/d of the stiffness floor
constexpr double kFloorReach = 0.1;  // ros2: gap / d within which a pair gets the floor (plus what the step closes)
constexpr double kFilterTolerance = 1e-2;                    // ros2: CG residual of the error filter
// rkc2's measured spectral radius: power iterations of at most this many evaluations, stopped
// when the estimate moves by less than kPowerConvergence; the stages are sized for
// kPowerSafety times it (rkc.f's 1.2); the measurement is renewed every kRhoCalibrationSteps.
constexpr int kPowerIterations = 30;
constexpr double kPowerConvergence = 0.01;
constexpr double kPowerSafety = 1.2;
constexpr std::int64_t kRhoCalibrationSteps = 50;
constexpr double kPowerStep = 1e-6;  // um (rad for angles): the largest entry of a perturbation

// rkc2's light passes: forces only (and overlaps if asked), restored on leaving.
struct ForcesOnly {
  HertzContacts& h;
  ForcesOnly(HertzContacts& c, bool on, bool overlaps) : h(c) {
    h.forces_only = on;
    h.with_overlaps = overlaps;
  }
  ~ForcesOnly() { h.forces_only = false; h.with_overlaps = false; }
};

struct Timer {
  double& acc;
  double t0 = wall_seconds();
  ~Timer() { acc += wall_seconds() - t0; }
};
}  // namespace

void Simulation::save_start() {
  const std::size_t n = cells_.size();
  // The friction factors of the start pose, in the cells' current order: a rebuild earlier in
  // this step may have reordered (and dropped) cells since step() computed them.
  if (!scene_->free_drag(cells_, drag_)) drag_.clear();
  fixed_ = cells_.frozen;
  const bool ros = config_.numerics.integrator == IntegratorKind::Ros2;
  if (ros) {
    const PhysicsParams& p = config_.physics;
    // A floor at the stiffness of a contact at overlap kNearContactOverlap d (stiff.hpp).
    const double k_floor = 1.5 * p.E * std::sqrt(p.diameter) * std::sqrt(kNearContactOverlap * p.diameter);
    op_.capture(cells_, list_, contacts_, p.zeta, k_floor, kFloorReach * p.diameter, drag_.empty() ? nullptr : drag_.data());
  }
  if (ros) {
    integrated_.resize(n);
    for (std::size_t i = 0; i < n; ++i) integrated_[i] = static_cast<std::uint32_t>(i);
    mobile_count_ = mobile().size();
  } else {
    integrated_ = mobile();
    mobile_count_ = integrated_.size();
  }
  // The start pose of the integrated cells, in their order, their start forces f0, friction
  // diagonal z and start velocities F0 = f0 / z (the RKC methods' first stage and power iteration).
  const std::size_t mi = integrated_.size();
  x0_.resize(mi); y0_.resize(mi); ux0_.resize(mi); uy0_.resize(mi); a0_.resize(mi);
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(mi);
  f0_.resize(m); z_.resize(m); F0_.resize(m);
  const double d = config_.physics.diameter;
  const double zeta = config_.physics.zeta;
  double d0 = 0;
#pragma omp parallel for schedule(static) reduction(max : d0) if (mi >= kParallelMinItems)
  for (std::size_t k = 0; k < mi; ++k) {
    const std::size_t i = integrated_[k];
    x0_[k] = cells_.x[i]; y0_[k] = cells_.y[i]; ux0_[k] = cells_.ux[i]; uy0_[k] = cells_.uy[i];
    a0_[k] = 0.5 * (cells_.length[i] - d);
    const bool fr = fixed_[i] != 0;
    if (!fr) d0 = std::max(d0, list_.drift_bound(cells_, i));
    const double l = cells_.length[i];
    f0_[3 * k] = fr ? 0.0 : contacts_.fx[i];
    f0_[3 * k + 1] = fr ? 0.0 : contacts_.fy[i];
    f0_[3 * k + 2] = fr ? 0.0 : contacts_.torque[i];
    const double zl = zeta * l * (drag_.empty() ? 1.0 : drag_[i]);
    z_[3 * k] = z_[3 * k + 1] = zl;
    z_[3 * k + 2] = zl * l * l / 12.0;
    for (int c = 0; c < 3; ++c) F0_[3 * k + c] = f0_[3 * k + c] / z_[3 * k + c];
  }
  start_drift_ = d0;
  rho_ = spectral_radius();
}

void Simulation::start_forces() {
  fixed_ = cells_.frozen;
  compute_contacts();
}

void Simulation::restore_start() {
  // Only the integrated cells move during an attempt.
  for (std::size_t k = 0; k < integrated_.size(); ++k) {
    const std::size_t i = integrated_[k];
    cells_.x[i] = x0_[k]; cells_.y[i] = y0_[k]; cells_.ux[i] = ux0_[k]; cells_.uy[i] = uy0_[k];
  }
}

bool Simulation::set_pose(const Eigen::VectorXd& Y, bool exact) {
  // Called once per stage. The new pose is kept in registers and the drift bound computed from
  // it on raw arrays, so that the loops vectorise: written as member accesses and a call the
  // loop ran scalar, reloading every pointer per cell, and took 7% of a W = 60 um strip's samples
  // (one thread, the other waiting).
  const std::size_t m = integrated_.size();
  const double half_skin = 0.5 * config_.numerics.skin;
  const double* __restrict yy = Y.data();
  const std::uint8_t* __restrict fixed = fixed_.data();
  const std::uint32_t* __restrict at = integrated_.data();
  const double* __restrict x0 = x0_.data();
  const double* __restrict y0 = y0_.data();
  const double* __restrict ux0 = ux0_.data();
  const double* __restrict uy0 = uy0_.data();
  const double* __restrict a0 = a0_.data();
  double* __restrict x = cells_.x.data();
  double* __restrict y = cells_.y.data();
  double* __restrict ux = cells_.ux.data();
  double* __restrict uy = cells_.uy.data();
  // Cell k at the stage pose; false when it stays put (ros2 takes frozen cells into the step).
  auto place = [&](std::size_t k, double& nx, double& ny, double& nux, double& nuy, int& bad) {
    const std::size_t i = at[k];
    const double th = yy[3 * k + 2];
    const double inv = 1.0 / std::sqrt(1.0 + th * th);
    nx = x0[k] + yy[3 * k];
    ny = y0[k] + yy[3 * k + 1];
    nux = (ux0[k] - th * uy0[k]) * inv;
    nuy = (uy0[k] + th * ux0[k]) * inv;
    const bool move = fixed[i] == 0;
    if (move) {
      x[i] = nx; y[i] = ny; ux[i] = nux; uy[i] = nuy;
    }
    bad |= move && !(std::isfinite(nx) && std::isfinite(ny) && std::isfinite(inv)) ? 1 : 0;
    return move;
  };
  int bad = 0;
  if (!exact) {
    // An inner stage needs only to know that every cell is within half the skin of its list
    // reference: its drift is at most the largest at the step's start pose (start_drift_) plus
    // how far it moved since (NeighbourList::turn_move_bound). That reads the stage and start
    // poses only, not the list's six per-cell reference arrays; only when it cannot show the
    // stage valid is the exact bound taken (below), so the answer is the same. The margin
    // covers the rounding of the two bounds.
    double moved = 0;
#pragma omp parallel for simd schedule(static) reduction(max : moved) reduction(| : bad) if (m >= kParallelMinItems)
    for (std::size_t k = 0; k < m; ++k) {
      double nx, ny, nux, nuy;
      const bool move = place(k, nx, ny, nux, nuy, bad);
      const double r = NeighbourList::turn_move_bound(yy[3 * k], yy[3 * k + 1], yy[3 * k + 2], a0[k]);
      moved = std::max(moved, move ? r : 0.0);
    }
    if (bad != 0) return false;
    const double bound = start_drift_ + moved;
    if (bound <= half_skin * (1 - 1e-9)) {
      max_drift_ = bound;
      return true;
    }
  }
  // The exact bound (NeighbourList::bound_from; after the above, the pose again, the same values).
  const NeighbourList::DriftBase db = list_.drift_base();
  const double* __restrict base = db.base;
  const double* __restrict bx = db.bx;
  const double* __restrict by = db.by;
  const double* __restrict bux = db.bux;
  const double* __restrict buy = db.buy;
  const double* __restrict ba = db.ba;
  double dmax = 0;
#pragma omp parallel for simd schedule(static) reduction(max : dmax) reduction(| : bad) if (m >= kParallelMinItems)
  for (std::size_t k = 0; k < m; ++k) {
    double nx, ny, nux, nuy;
    const bool move = place(k, nx, ny, nux, nuy, bad);
    const std::size_t i = at[k];
    const double drift = NeighbourList::bound_from(base[i], nx - bx[i], ny - by[i], nux - bux[i], nuy - buy[i], a0[k], ba[i]);
    dmax = std::max(dmax, move ? drift : 0.0);
  }
  max_drift_ = dmax;
  return bad == 0 && dmax <= half_skin;
}

void Simulation::compute_contacts() {
  const PhysicsParams& p = config_.physics;
  {
    Timer t{profile_.contacts};
    stats_ = contacts_.compute(cells_, list_, scene_->period_x(), p.E, p.diameter, scene_->wall(), adhesion());
  }
  ++profile_.force_evals;
}

bool Simulation::evaluate(Eigen::VectorXd& f) {
  compute_contacts();
  const std::size_t m = integrated_.size();
  f.resize(3 * static_cast<Eigen::Index>(m));
  const std::uint32_t* __restrict at = integrated_.data();
  double* __restrict out = f.data();
  int bad = 0;
#pragma omp parallel for schedule(static) reduction(| : bad) if (m >= kParallelMinItems)
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = at[k];
    const bool fr = fixed_[i] != 0;
    out[3 * k] = fr ? 0.0 : contacts_.fx[i];
    out[3 * k + 1] = fr ? 0.0 : contacts_.fy[i];
    out[3 * k + 2] = fr ? 0.0 : contacts_.torque[i];
    bad |= std::isfinite(out[3 * k]) && std::isfinite(out[3 * k + 1]) && std::isfinite(out[3 * k + 2]) ? 0 : 1;
  }
  return stats_.max_overlap <= config_.numerics.max_overlap && bad == 0;
}

double Simulation::error_norm(const Eigen::VectorXd& e) const {
  if (mobile_count_ == 0) return 0;
  const double d = config_.physics.diameter;
  const double* ee = e.data();
  const std::uint32_t* at = integrated_.data();
  // Frozen rows (ros2) are zero.
  const double s = fixed_block_sum(integrated_.size(), [&](std::size_t k) {
    const double a = 0.5 * (cells_.length[at[k]] - d);
    const double r = std::sqrt(ee[3 * k] * ee[3 * k] + ee[3 * k + 1] * ee[3 * k + 1]) + a * std::fabs(ee[3 * k + 2]);
    return r * r;
  });
  return std::sqrt(s / static_cast<double>(mobile_count_)) / config_.numerics.tolerance;
}

double Simulation::spectral_radius() const {
  // The estimate adaptive_euler uses (4 sum(dF/dh) / (zeta l), an overestimate: docs/MODEL_NOTES.md),
  // and the rotational stiffness of the contact model's blends, 12 k_rot / (zeta l^3).
  double lmax = 0;
  const double zeta = config_.physics.zeta;
  for (const std::uint32_t i : integrated_)
    if (!fixed_[i]) {
      const double l = cells_.length[i], zl = zeta * l * (drag_.empty() ? 1.0 : drag_[i]);
      const double trans = kStabilityRateFactor * contacts_.stiffness[i] / zl;
      const double rot = 12.0 * contacts_.rotational_stiffness[i] / (zl * l * l);
      lmax = std::max(lmax, std::max(trans, rot));
    }
  return lmax;
}

double Simulation::measured_rho_ratio() {
  const Eigen::Index m = f0_.size();
  if (m == 0 || !(rho_ > 0)) return 0;
  ++profile_.rho_calibrations;
  // J v ~ (F(y0 + v) - F(y0)) for a small v: the start velocities F0 are the first v (rkc.f
  // starts from them too), each J v the next. A frozen row stays 0.
  Eigen::VectorXd v = F0_, w(m);
  double lam = 0;
  bool ok = false;
  for (int it = 0; it < kPowerIterations; ++it) {
    double vmax = 0;
    for (Eigen::Index k = 0; k < m; ++k) vmax = std::max(vmax, std::fabs(v[k]));
    if (!(vmax > 0) || !std::isfinite(vmax)) break;
    v *= kPowerStep / vmax;
    yb_ = v;
    if (!set_pose(yb_, false)) break;
    {
      const ForcesOnly light(contacts_, true, false);
      if (!evaluate(fa_)) break;
    }
    ++profile_.power_iterations;
    double vv = 0, ww = 0;
    for (Eigen::Index k = 0; k < m; ++k) {
      w[k] = fa_[k] / z_[k] - F0_[k];
      vv += v[k] * v[k];
      ww += w[k] * w[k];
    }
    const double next = std::sqrt(ww / vv);
    if (!std::isfinite(next)) break;
    ok = true;
    const bool settled = it >= 2 && std::fabs(next - lam) <= kPowerConvergence * next;
    lam = next;
    if (settled) break;
    v.swap(w);
  }
  restore_start();
  return ok ? lam / rho_ : 0.0;
}

Simulation::Attempt Simulation::rkc_attempt(double dt, double& err) {
  const Numerics& nu = config_.numerics;
  const bool first_order = nu.integrator == IntegratorKind::Rkc1;
  // The stages are sized for the measured radius (times a safety), never for more than the
  // per-cell estimate allows.
  if (rho_calibrated_at_ < 0 || steps_ - rho_calibrated_at_ >= kRhoCalibrationSteps) {
    rho_ratio_ = measured_rho_ratio();
    rho_calibrated_at_ = steps_;
  }
  const double rho = rho_ratio_ > 0 ? rho_ * std::min(1.0 / nu.stability_safety, kPowerSafety * rho_ratio_)
                                    : rho_ / nu.stability_safety;
  const double eps = nu.rkc_damping;
  int s = first_order ? rkc1_stages(dt * rho, eps) : rkc2_stages(dt * rho, eps);
  if (s > nu.max_stages) return Attempt::Failed;  // the caller shortens dt
  if (static_cast<int>(rkc_.size()) <= s) rkc_.resize(s + 1);
  const int order = first_order ? 1 : 2;
  if (rkc_[s].stages != s || rkc_[s].damping != eps || rkc_[s].order != order)
    rkc_[s] = first_order ? rkc1_coefficients(s, eps) : rkc2_coefficients(s, eps);
  const RkcCoefficients& c = rkc_[s];
  profile_.stages += s;
  // Velocities F = Z^-1 f. ya_ = Y_(j-2), yb_ = Y_(j-1), yc_ = Y_j. The stage combinations
  // are elementwise loops over threads (as Eigen expressions they ran on one thread and cost
  // a fifth of the step on two).
  const Eigen::Index m = f0_.size();
  const bool split = m >= static_cast<Eigen::Index>(3 * kParallelMinItems);
  ya_.resize(m); yb_.resize(m); yc_.resize(m);
  {
    const double mut1 = c.mut[1] * dt;
    const double* __restrict F = F0_.data();
    double* __restrict a = ya_.data();
    double* __restrict b = yb_.data();
#pragma omp parallel for simd schedule(static) if (split)
    for (Eigen::Index k = 0; k < m; ++k) {
      a[k] = 0.0;
      b[k] = mut1 * F[k];
    }
  }
  // The inner stages need forces only. The last evaluation is a full one when no growth follows
  // (the next step starts from it: stiffness for rho, per-cell overlaps for waking, statistics
  // for measurements), else forces-only with overlaps (below).
  for (int j = 2; j <= s; ++j) {
    if (!set_pose(yb_, false)) return max_drift_ > 0.5 * nu.skin ? Attempt::ListInvalid : Attempt::Failed;
    {
      const ForcesOnly light(contacts_, true, false);
      if (!evaluate(fa_)) return Attempt::Failed;
    }
    const double mu = c.mu[j], nuj = c.nu[j], mut = c.mut[j] * dt, gt = c.gt[j] * dt;
    const double* __restrict a = ya_.data();
    const double* __restrict b = yb_.data();
    const double* __restrict fa = fa_.data();
    const double* __restrict z = z_.data();
    const double* __restrict f0 = F0_.data();
    double* __restrict out = yc_.data();
    if (first_order) {  // gt_j = 0: no start-velocity stream to read
#pragma omp parallel for simd schedule(static) if (split)
      for (Eigen::Index k = 0; k < m; ++k) out[k] = mu * b[k] + nuj * a[k] + mut * (fa[k] / z[k]);
    } else {
#pragma omp parallel for simd schedule(static) if (split)
      for (Eigen::Index k = 0; k < m; ++k) out[k] = mu * b[k] + nuj * a[k] + mut * (fa[k] / z[k]) + gt * f0[k];
    }
    std::swap(ya_, yb_);
    std::swap(yb_, yc_);
  }
  if (!set_pose(yb_)) return max_drift_ > 0.5 * nu.skin ? Attempt::ListInvalid : Attempt::Failed;
  // When growth follows this step (the usual case: growth_dt is shorter than the step), the next
  // step starts from a full pass after growth, so this one need only give the forces, the
  // largest overlap, and the overlaps that the freezing check and the metrics read in between:
  // a forces-only pass with overlaps, on the near pairs (on a W = 500 um strip a full pass cost
  // 2.4x a near-pair pass, and there were two per step). The same values as a full pass.
  end_light_ = growth_due(time_ + dt);
  {
    const ForcesOnly light(contacts_, end_light_, end_light_);
    if (!evaluate(fa_)) return Attempt::Failed;
  }
  // rkc2: Sommeijer et al. (1998) Eq. (2.9), est = (12 (y_n - y_n+1) + 6 dt (F_n + F_n+1)) / 15.
  // rkc1: its local error error_factor dt^2 y'', as error_factor dt (F_n+1 - F_n).
  // (Elementwise loops over threads, with the same operations in the same order.)
  {
    const double six_dt = 6.0 * dt, e1 = c.error_factor * dt;
    const double* __restrict b = yb_.data();
    const double* __restrict F = F0_.data();
    const double* __restrict fa = fa_.data();
    const double* __restrict z = z_.data();
    double* __restrict e = yc_.data();
    if (first_order) {
#pragma omp parallel for simd schedule(static) if (split)
      for (Eigen::Index k = 0; k < m; ++k) e[k] = e1 * (fa[k] / z[k] - F[k]);
    } else {
#pragma omp parallel for simd schedule(static) if (split)
      for (Eigen::Index k = 0; k < m; ++k) e[k] = (-12.0 * b[k] + six_dt * (F[k] + fa[k] / z[k])) / 15.0;
    }
  }
  err = error_norm(yc_);
  return Attempt::Done;
}

Simulation::Attempt Simulation::ros2_attempt(double dt, double& err) {
  const Numerics& nu = config_.numerics;
  const double c = kGamma * dt;
  op_.set_scale(c, dt);
  contacts_.keep_jacobian = false;  // the operator reads the start normals in place
  struct Restore {
    HertzContacts& h;
    ~Restore() { h.keep_jacobian = true; }
  } restore{contacts_};
  // (Z + gamma dt K) k1 = f(y_n)
  CgResult r = conjugate_gradients(op_, f0_, ka_, nu.cg_tolerance, nu.cg_max_iterations);
  profile_.cg_iterations += r.iterations;
  if (!r.converged) return Attempt::Failed;
  ya_ = dt * ka_;
  if (!set_pose(ya_)) return max_drift_ > 0.5 * nu.skin ? Attempt::ListInvalid : Attempt::Failed;
  if (!evaluate(fa_)) return Attempt::Failed;
  // (Z + gamma dt K) k2 = f(y_n + dt k1) - 2 Z k1
  // (Zero on frozen rows: fa_ is masked there and k1 solved to zero.)
  rhs_ = fa_ - 2.0 * z_.cwiseProduct(ka_);
  r = conjugate_gradients(op_, rhs_, kb_, nu.cg_tolerance, nu.cg_max_iterations);
  profile_.cg_iterations += r.iterations;
  if (!r.converged) return Attempt::Failed;
  yb_ = (1.5 * dt) * ka_ + (0.5 * dt) * kb_;
  if (!set_pose(yb_)) return max_drift_ > 0.5 * nu.skin ? Attempt::ListInvalid : Attempt::Failed;
  // The end pose is evaluated (with the Jacobian data: the next step starts from it unless
  // growth changes the cells) so that an overlap past max_overlap rejects this step.
  contacts_.keep_jacobian = true;
  if (!evaluate(fa_)) return Attempt::Failed;
  // Embedded first-order solution y_n + dt k1: est = dt (k1 + k2) / 2. Its stiff part is
  // large even where the solution is right (the embedded method is not L-stable: a transient
  // that ros2 damps in one step, a newborn pair pushing apart, leaves 0.4 of itself in the
  // estimate). Filtered as in Hairer & Wanner's RADAU5 (IV.8): est <- (Z + gamma dt K)^-1 Z est,
  // which keeps the smooth part and damps the stiff one; a loose solve is enough for a norm.
  rhs_ = z_.cwiseProduct((0.5 * dt) * (ka_ + kb_));
  r = conjugate_gradients(op_, rhs_, yc_, kFilterTolerance, nu.cg_max_iterations);
  profile_.cg_iterations += r.iterations;
  err = error_norm(yc_);
  return Attempt::Done;
}

bool Simulation::stiff_step(double& dt_out) {
  const Numerics& nu = config_.numerics;
  const bool ros = nu.integrator == IntegratorKind::Ros2;
  // Frozen cells pushed clearly harder than when they froze take part again; their pairs with
  // other frozen cells are not listed, so those are added (below) before they move.
  int woke = 0;
  bool rebuilt = false;  // the list was built for the wake: every cell is at its reference
  mobile();  // fresh, and with it the frozen cells that can wake
  woken_.clear();
  for (const std::uint32_t i : watch_) {
    if (cells_.frozen[i] && contacts_.max_overlap[i] > cells_.frozen_overlap[i] + nu.wake_overlap) {
      cells_.frozen[i] = 0;
      woken_.push_back(i);
      ++woke;
    }
  }
  if (woke > 0) {
    mobile_stale_ = true;
    profile_.wakes += woke;
    // The woken cells' pairs with frozen ones were not listed: a refresh that re-references
    // them appends those (and re-references the cells past a quarter of the skin, as after a
    // stage that ran too far), or else a build. Not while the frozen archive holds cells: it
    // keeps archived cells away only from the cells mobile at its last update, and a woken
    // cell may lie next to an archived tile, which only a build (restoring it) lists.
    rebuilt = archive_.size() > 0 || !refresh_neighbours(0.25 * nu.skin, 0.0, &woken_);
    if (rebuilt) rebuild_neighbours(BuildCause::Wake);
    start_forces();
    rho_calibrated_at_ = -1;  // new mobile cells: measure the radius again
  }
  if (next_dt_ <= 0) next_dt_ = nu.dt;
  const double stop = step_limit();
  // Of the error estimate's leading term, minus one (ros2's is its embedded first-order step's).
  const double order = ros || nu.integrator == IntegratorKind::Rkc1 ? 1.0 : 2.0;
  double dt = std::min(next_dt_, nu.dt_max);
  // Rebuild first when the drift of the last step says this one would pass skin / 2: cheaper
  // than an attempt thrown away.
  bool fresh = rebuilt;
  if (!fresh && !ahead_ok_ && max_drift_ + 1.2 * drift_rate_ * dt > 0.5 * nu.skin) {
    rebuild_neighbours(BuildCause::Ahead);
    start_forces();
    fresh = true;
  }
  double drift_start = max_drift_;  // after any refresh or rebuild for this step (below too)
  save_start();
  const char* last_reason = "";
  // integrate_seconds: the step's own work, without its force evaluations and list builds
  // (counted in contact_seconds and neighbour_seconds).
  struct OwnTime {
    StepProfile& p;
    double t0 = wall_seconds(), c0 = p.contacts, n0 = p.neighbours;
    ~OwnTime() { p.integrate += (wall_seconds() - t0) - (p.contacts - c0) - (p.neighbours - n0); }
  } own{profile_};
  // The proposal this step starts from; kept for the next step if the step is only cut to land
  // on `stop` (a list retry keeps it too), dropped once an attempt is rejected or fails.
  double proposal = dt;
  for (int attempt = 0;; ++attempt) {
    if (time_ < stop && time_ + dt > stop) dt = stop - time_;
    double err = 0;
    const Attempt a = ros ? ros2_attempt(dt, err) : rkc_attempt(dt, err);
    if (a == Attempt::Done && err <= 1.0) {
      const double grow = err > 0 ? 0.9 * std::pow(err, -1.0 / (order + 1.0)) : 5.0;
      next_dt_ = std::min(nu.dt_max, dt * std::clamp(grow, 0.2, 5.0));
      // A step cut short to land on `stop` says nothing against the proposal it was cut from.
      if (proposal > dt) next_dt_ = std::max(next_dt_, std::min(proposal, nu.dt_max));
      dt_out = dt;
      // The last evaluation was at the accepted pose; a forces-only one left the stiffness and
      // the near marks of the last full pass (the start pose, or a rejected attempt's end).
      forces_current_ = ros || !end_light_;
      drift_rate_ = std::max(0.0, max_drift_ - drift_start) / dt;
      // How far each integrated cell's end points moved (at its start half-length), for the next
      // step's look-ahead (mechanics_step).
      step_move_.assign(cells_.size(), 0.0);
      for (std::size_t k = 0; k < integrated_.size(); ++k) {
        const std::size_t i = integrated_[k];
        if (fixed_[i]) continue;
        step_move_[i] = NeighbourList::bound_from(0.0, cells_.x[i] - x0_[k], cells_.y[i] - y0_[k], cells_.ux[i] - ux0_[k],
                                                  cells_.uy[i] - uy0_[k], a0_[k], a0_[k]);
      }
      step_move_dt_ = dt;
      profile_.cell_steps += static_cast<double>(mobile_count_);
      return true;
    }
    if (a == Attempt::ListInvalid && !fresh) {
      // The cells that ran past half the skin (the attempt stopped at their stage pose).
      ran_far_.clear();
      const double far = 0.25 * nu.skin;
      for (const std::uint32_t i : integrated_)
        if (!fixed_[i] && !(list_.drift_bound(cells_, i) <= far)) ran_far_.push_back(i);
    }
    restore_start();
    if (ros && !(a == Attempt::ListInvalid && !fresh)) {
      // The attempt's evaluations overwrote the start normals the operator reads.
      start_forces();
      save_start();
    }
    if (a == Attempt::ListInvalid && !fresh) {
      // Re-reference, at the start pose, the cells that ran far and those that had drifted most,
      // or rebuild (which may reorder and drop cells): start again either way.
      const double half_skin = 0.5 * nu.skin;
      if (!refresh_neighbours(0.5 * half_skin, 0.5 * half_skin, &ran_far_)) rebuild_neighbours(BuildCause::Stage);
      fresh = true;
      start_forces();
      save_start();
      drift_start = max_drift_;  // else the drift rate it leaves the next step reads as ~0
      ++profile_.retries;
      last_reason = "a stage drifted past half the neighbour-list skin";
      continue;
    }
    proposal = 0;
    if (a == Attempt::Done) {
      ++profile_.rejected;
      // Measure the radius again before the next attempt, unless it was measured at this very
      // start pose (the same pose and forces give the same numbers).
      if (rho_calibrated_at_ != steps_) rho_calibrated_at_ = -1;
      dt *= std::clamp(0.9 * std::pow(err, -1.0 / (order + 1.0)), 0.2, 0.9);
      last_reason = "the error estimate exceeded numerics.tolerance";
    } else {
      ++profile_.retries;
      dt *= a == Attempt::ListInvalid ? 0.5 : 0.25;
      last_reason = a == Attempt::ListInvalid ? "a stage drifted past half the neighbour-list skin"
                    : ros ? "a stage overlap passed numerics.max_overlap, or a linear solve did not converge"
                          : "a stage overlap passed numerics.max_overlap, or it needed more than numerics.max_stages stages";
    }
    if (dt < kMinDt || attempt > 60) {
      start_forces();  // forces consistent with the restored start pose, for measurements
      return fail(format("%s cannot meet numerics.tolerance = %.3g um at t = %.6g h (step %lld): the step fell to %.3g h "
                         "after %d attempts; last: %s",
                         integrator_name(nu.integrator), nu.tolerance, time_, static_cast<long long>(steps_), dt,
                         attempt + 1, last_reason));
    }
  }
}

}  // namespace colony
