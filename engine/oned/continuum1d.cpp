#include "engine/oned/continuum1d.hpp"

#include <algorithm>
#include <cmath>

#include "engine/core/support.hpp"
#include "engine/nutrient/field1d.hpp"
#include "engine/output/h5_writer.hpp"

namespace colony {

namespace {

// What both continuum models share: the grid, the nutrient, the clock, the front bound.
class Continuum1D : public Model {
 public:
  explicit Continuum1D(const RunConfig& c) : cfg_(c), p_(c.physics), n_(c.numerics) {
    const int n = static_cast<int>(std::ceil(n_.domain_length / n_.grid_spacing));
    field_.init(n, n_.grid_spacing, p_.c0, p_.D);
    sink_.assign(n, 0.0);
    taken_.assign(n, 0.0);
  }

  const RunConfig& config() const override { return cfg_; }
  double time() const override { return time_; }
  std::int64_t steps() const override { return steps_; }
  std::int64_t cell_count() const override { return 0; }
  double cell_steps() const override { return unknown_steps_; }

  bool step() override {
    if (status() != RunStatus::Running) return false;
    const double t0 = wall_seconds();
    const double dt = cfg_.numerics.dt;
    if (!advance(dt)) return false;
    time_ += dt;
    ++steps_;
    unknown_steps_ += field_.size();
    solve_seconds_ += wall_seconds() - t0;
    const double bound = field_.length() - n_.domain_margin;
    if (front() >= bound)
      return finish(format("the front reached the domain bound x = %.6g um (the grid's end minus domain_margin) at t = %.6g h",
                        bound, time_));
    return true;
  }

  void write_metadata(ResultWriter& w) const override { w.write_metadata(cfg_, 0.0, 1, field_.length(), false); }

  std::vector<std::pair<std::string, double>> timing() const override {
    return {{"solve_seconds", solve_seconds_}, {"newton_iterations", static_cast<double>(newton_)}};
  }

  void save_state(StateWriter& w) const override {
    w.put("model", static_cast<std::int32_t>(cfg_.scene));
    field_.save(w);
    w.put("time", time_); w.put("unknown_steps", unknown_steps_); w.put("steps", steps_); w.put("newton", newton_);
    speed_.save(w, "speed");
    save_own(w);
  }

  void load_state(StateReader& r) override {
    std::int32_t model = -1;
    r.get("model", model);
    if (model != static_cast<std::int32_t>(cfg_.scene))
      throw StateError(std::string("checkpoint state: of another scene than ") + scene_name(cfg_.scene));
    field_.load(r);
    r.get("time", time_); r.get("unknown_steps", unknown_steps_); r.get("steps", steps_); r.get("newton", newton_);
    speed_.load(r, "speed");
    load_own(r);
    r.done();
  }

 protected:
  // The model's own state beyond the nutrient, clocks and speed fit.
  virtual void save_own(StateWriter& w) const = 0;
  virtual void load_own(StateReader& r) = 0;
  virtual bool advance(double dt) = 0;
  virtual double front() const = 0;

  Metrics base_metrics(double biomass) {
    Metrics m;
    m.step = steps_;
    m.time = time_;
    m.biomass = biomass;
    m.nutrient_consumed = field_.consumed();
    m.front_position = front();
    m.speed = speed_.add(time_, m.front_position, 10 * cfg_.output.metrics_interval);
    m.dt = cfg_.numerics.dt;
    m.beta = p_.beta();
    double active = 0;
    const int n = field_.size();
    for (int i = 0; i < n; ++i) active += p_.monod(field_.values()[i]) * filled(i) * field_.spacing();
    m.active_layer_width = active / p_.monod(p_.c0);
    return m;
  }
  virtual double filled(int i) const = 0;  // fraction of node i's cell covered by the colony

  RunConfig cfg_;
  PhysicsParams p_;
  Numerics n_;
  Field1D field_;
  std::vector<double> sink_, taken_;
  double time_ = 0, unknown_steps_ = 0, solve_seconds_ = 0;
  std::int64_t steps_ = 0, newton_ = 0;
  TrailingSpeed speed_;
};

class Incompressible final : public Continuum1D {
 public:
  explicit Incompressible(const RunConfig& c) : Continuum1D(c), x0_(c.numerics.initial_length),
                                                x0_initial_(x0_) {}

  Metrics measure() override {
    Metrics m = base_metrics(p_.rho0 * x0_);
    m.packing_fraction = 1.0;
    return m;
  }

  void write_snapshot(ResultWriter& w) const override {
    w.append_field_1d("c", steps_, time_, field_.values(), field_.spacing(), "");
    std::vector<double> rho(field_.size()), v(field_.size(), 0.0);
    // Incompressible: v(x) = phi int_0^x f(c) dx inside the colony, 0 beyond it.
    double acc = 0;
    const double h = field_.spacing();
    for (int i = 0; i < field_.size(); ++i) {
      rho[i] = p_.rho0 * filled(i);
      const double inc = p_.phi * p_.monod(field_.values()[i]) * filled(i) * h;
      v[i] = filled(i) > 0 ? acc + 0.5 * inc : 0.0;
      acc += inc;
    }
    w.append_field_1d("rho", steps_, time_, rho, h, "");
    w.append_field_1d("v", steps_, time_, v, h, "0.00027777777777777778 um s-1");
  }

 protected:
  void save_own(StateWriter& w) const override { w.put("x0", x0_); }
  void load_own(StateReader& r) override { r.get("x0", x0_); }
  double front() const override { return x0_; }
  double filled(int i) const override {
    const double h = field_.spacing();
    return std::clamp((x0_ - i * h) / h, 0.0, 1.0);
  }

  bool advance(double dt) override {
    const int n = field_.size();
    const std::vector<double>& c = field_.values();
    for (int i = 0; i < n; ++i) sink_[i] = p_.k * p_.rho0 * filled(i) / (p_.c_half + c[i]);
    field_.step(dt, sink_, taken_);
    double u = 0;
    for (int i = 0; i < n; ++i) u += taken_[i];
    x0_ += (p_.phi / p_.k) * u / p_.rho0;
    if (!std::isfinite(x0_)) return fail(format("non-finite front position at t = %.6g h", time_));
    return true;
  }

 private:
  double x0_, x0_initial_;
};

class Compressible final : public Continuum1D {
 public:
  explicit Compressible(const RunConfig& c) : Continuum1D(c) {
    const int n = field_.size();
    rho_.assign(n, 0.0);
    const double h = field_.spacing();
    // A packed colony on [0, initial_length): rho = rho0, the last cell filled in part.
    for (int i = 0; i < n; ++i) rho_[i] = p_.rho0 * std::clamp((n_.initial_length - i * h) / h, 0.0, 1.0);
    mu_ = p_.zeta / (p_.diameter * p_.rho0);
    lower_.assign(n, 0.0); diag_.assign(n, 0.0); upper_.assign(n, 0.0); rhs_.assign(n, 0.0);
    pr_.assign(n, 0.0); dp_.assign(n, 0.0); b_.assign(n, 0.0); trial_.assign(n, 0.0);
    start_.assign(n, 0.0); step_.assign(n, 0.0); probe_.assign(n, 0.0);
  }

  Metrics measure() override {
    Metrics m = base_metrics(biomass());
    // Density behind the front: the mean over [0.3, 0.7] x the front position (the back holds
    // the initial colony, fed while it was small; the front holds the active layer).
    const double h = field_.spacing();
    const int i0 = static_cast<int>(0.3 * front() / h), i1 = std::max(i0 + 1, static_cast<int>(0.7 * front() / h));
    double s = 0;
    for (int i = i0; i < i1; ++i) s += rho_[i];
    m.packing_fraction = s / (i1 - i0) / p_.rho0;
    double pmax = 0;
    for (double r : rho_) pmax = std::max(pmax, 1.0 - p_.rho0 / std::max(r, p_.rho0));
    m.max_overlap = pmax;  // strain 1 - rho0/rho: the overlap h/d of the paper's mapping
    return m;
  }

  void write_snapshot(ResultWriter& w) const override {
    const int n = field_.size();
    const double h = field_.spacing();
    std::vector<double> p(n), v(n, 0.0);
    for (int i = 0; i < n; ++i) p[i] = hertz_pressure(rho_[i], p_.rho0, p_.E);
    // Node velocity: the mean of the face fluxes over the node density.
    for (int i = 0; i < n; ++i) {
      if (rho_[i] <= 0) continue;
      const double jl = i > 0 ? -(p[i] - p[i - 1]) / (mu_ * h) : 0.0;
      const double jr = i + 1 < n ? -(p[i + 1] - p[i]) / (mu_ * h) : 0.0;
      v[i] = 0.5 * (jl + jr) / rho_[i];
    }
    w.append_field_1d("c", steps_, time_, field_.values(), h, "");
    w.append_field_1d("rho", steps_, time_, rho_, h, "");
    w.append_field_1d("v", steps_, time_, v, h, "0.00027777777777777778 um s-1");
    w.append_field_1d("p", steps_, time_, p, h, "Pa");
  }

  const std::vector<double>& density() const { return rho_; }

  std::vector<std::pair<std::string, double>> timing() const override {
    auto t = Continuum1D::timing();
    t.push_back({"pressure_substeps", static_cast<double>(substeps_)});
    return t;
  }

 protected:
  void save_own(StateWriter& w) const override {
    w.put("rho", rho_);
    w.put("mu", mu_);
    w.put("substeps", substeps_);
  }
  void load_own(StateReader& r) override {
    r.get("rho", rho_);
    r.get("mu", mu_);
    r.get("substeps", substeps_);
    if (rho_.size() != static_cast<std::size_t>(field_.size())) throw StateError("checkpoint state: rho has another size than the grid");
  }
  double biomass() const {
    double s = 0;
    for (double r : rho_) s += r;
    return s * field_.spacing();
  }
  double front() const override {
    // Covered length: every cell at rho >= rho0 counts whole, the edge cell in part.
    double s = 0;
    for (double r : rho_) s += std::min(r / p_.rho0, 1.0);
    return s * field_.spacing();
  }
  double filled(int i) const override { return std::min(rho_[i] / p_.rho0, 1.0); }

  bool advance(double dt) override {
    const int n = field_.size();
    const double h = field_.spacing();
    const std::vector<double>& c = field_.values();
    for (int i = 0; i < n; ++i) sink_[i] = p_.k * rho_[i] / (p_.c_half + c[i]);
    field_.step(dt, sink_, taken_);
    // Right-hand side: old density plus the biomass made from the nutrient just taken.
    for (int i = 0; i < n; ++i) b_[i] = rho_[i] + (p_.phi / p_.k) * taken_[i] / h;
    // The whole grid: a window ending just past the edge would let the edge advance by at
    // most one node per step (a cap of h / dt on the front speed); empty nodes cost little
    // (p = p' = 0 there: identity rows).
    const int m = n;
    for (int i = 0; i < n; ++i) trial_[i] = rho_[i];
    // The pressure step, in k equal substeps (each taking 1/k of the growth source) when Newton
    // fails on the whole step: k = 1, 2, 4, ... The substeps are stated in the timing.
    bool ok = false;
    for (int k = 1; k <= 1024 && !ok; k *= 2) {
      for (int i = 0; i < n; ++i) trial_[i] = rho_[i];
      ok = true;
      for (int j = 0; j < k && ok; ++j) {
        for (int i = 0; i < m; ++i) start_[i] = trial_[i] + (b_[i] - rho_[i]) / k;
        ok = pressure_solve(dt / k, m);
        substeps_ += 1;
      }
    }
    if (!ok)
      return fail(format("Newton did not converge with 1024 substeps at t = %.6g h (dt = %.4g h): take a smaller numerics.dt",
                      time_, dt));
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(trial_[i])) return fail(format("non-finite density at t = %.6g h", time_));
      rho_[i] = trial_[i];
    }
    return true;
  }

 private:
  // max_i |rho_i - a (p_(i+1) - 2 p_i + p_(i-1)) - start_i| over the window, mirrored ends;
  // fills the Newton system when `jacobian`.
  double residual(const std::vector<double>& y, double a, int m, bool jacobian) {
    for (int i = 0; i < m; ++i) {
      pr_[i] = hertz_pressure(y[i], p_.rho0, p_.E);
      if (jacobian) dp_[i] = hertz_pressure_slope(y[i], p_.rho0, p_.E);
    }
    double worst = 0;
    for (int i = 0; i < m; ++i) {
      const double pl = i > 0 ? pr_[i - 1] : pr_[i];
      const double prr = i + 1 < m ? pr_[i + 1] : pr_[i];
      const double r = -(y[i] - a * (prr - 2 * pr_[i] + pl) - start_[i]);
      worst = std::max(worst, std::fabs(r));
      if (!jacobian) continue;
      rhs_[i] = r;
      const int nb = (i > 0) + (i + 1 < m);
      diag_[i] = 1.0 + a * nb * dp_[i];
      lower_[i] = i > 0 ? -a * dp_[i - 1] : 0.0;
      upper_[i] = i + 1 < m ? -a * dp_[i + 1] : 0.0;
    }
    return worst;
  }

  // Backward Euler of rho_t = (p(rho)_x / mu)_x over dt from start_ into trial_ (window of m
  // nodes): Newton with backtracking on the largest residual; the result is then rebuilt from
  // the face fluxes of the converged pressure, so mass is conserved to rounding.
  bool pressure_solve(double dt, int m) {
    const double h = field_.spacing();
    const double a = dt / (mu_ * h * h);
    const double tol = n_.newton_tolerance * p_.rho0;
    for (int i = 0; i < m; ++i) trial_[i] = start_[i];
    double worst = residual(trial_, a, m, true);
    bool converged = worst <= tol;
    for (int it = 0; it < 40 && !converged; ++it) {
      ++newton_;
      solve_tridiagonal(lower_, diag_, upper_, rhs_, m);
      // Never below zero: clip the components that would cross it (a global damping would
      // stall at a node that is already empty).
      for (int i = 0; i < m; ++i)
        if (trial_[i] + rhs_[i] < 0) rhs_[i] = -trial_[i];
      double lambda = 1.0;
      step_.assign(rhs_.begin(), rhs_.begin() + m);
      double next = 0;
      for (int back = 0; back < 12; ++back, lambda *= 0.5) {
        for (int i = 0; i < m; ++i) probe_[i] = trial_[i] + lambda * step_[i];
        next = residual(probe_, a, m, false);
        if (next < worst) break;
      }
      for (int i = 0; i < m; ++i) trial_[i] = probe_[i];
      worst = residual(trial_, a, m, true);
      converged = worst <= tol;
    }
    if (!converged) return false;
    for (int i = 0; i < m; ++i) pr_[i] = hertz_pressure(trial_[i], p_.rho0, p_.E);
    double in = 0;
    for (int i = 0; i < m; ++i) {
      const double out = i + 1 < m ? pr_[i + 1] - pr_[i] : 0.0;
      trial_[i] = start_[i] + a * (out - in);
      in = out;
    }
    return true;
  }

  std::vector<double> rho_, lower_, diag_, upper_, rhs_, pr_, dp_, b_, trial_, start_, step_, probe_;
  double mu_ = 1;
  std::int64_t substeps_ = 0;
};

}  // namespace

double hertz_pressure(double rho, double rho0, double E) {
  if (rho <= rho0) return 0.0;
  const double s = 1.0 - rho0 / rho;
  return E * s * std::sqrt(s);
}

double hertz_pressure_slope(double rho, double rho0, double E) {
  if (rho <= rho0) return 0.0;
  const double s = 1.0 - rho0 / rho;
  return 1.5 * E * std::sqrt(s) * rho0 / (rho * rho);
}

std::unique_ptr<Model> make_continuum_incompressible(const RunConfig& c) { return std::make_unique<Incompressible>(c); }
std::unique_ptr<Model> make_continuum_compressible(const RunConfig& c) { return std::make_unique<Compressible>(c); }

}  // namespace colony
