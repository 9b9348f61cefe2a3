#include "engine/oned/agents1d.hpp"

#include <algorithm>
#include <cmath>

#include "engine/agents2d/growth.hpp"
#include "engine/core/rng.hpp"
#include "engine/core/support.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/nutrient/field1d.hpp"
#include "engine/output/h5_writer.hpp"

namespace colony {

namespace {

class Agents1D final : public Model {
 public:
  explicit Agents1D(const RunConfig& c) : cfg_(c), p_(c.physics), n_(c.numerics) {
    const int nodes = static_cast<int>(std::ceil(n_.domain_length / n_.grid_spacing));
    field_.init(nodes, n_.grid_spacing, p_.c0, p_.D);
    sink_.assign(nodes, 0.0);
    deposit_.assign(nodes, 0.0);
    // Cells touching end to end from the wall, each at a random point of its cycle.
    const double d = p_.diameter;
    double cursor = 0;
    for (std::uint64_t k = 0;; ++k) {
      const std::int64_t id = next_id_;
      const double ldiv = division_length(p_, cfg_.seed, id);
      const double phase = random_uniform(cfg_.seed, RngStream::InitialState, k);
      const double l = 0.5 * ldiv * (1 + phase);
      if (cursor + l > n_.initial_length && !x_.empty()) break;
      x_.push_back(cursor + 0.5 * l);
      len_.push_back(l);
      ldiv_.push_back(ldiv);
      id_.push_back(id);
      lineage_.push_back(id);
      ++next_id_;
      cursor += l;
    }
    for (double l : len_) biomass_initial_ += l * d;
    esd_ = p_.E * std::sqrt(d);
  }

  const RunConfig& config() const override { return cfg_; }
  double time() const override { return time_; }
  std::int64_t steps() const override { return steps_; }
  std::int64_t cell_count() const override { return static_cast<std::int64_t>(x_.size()); }
  double cell_steps() const override { return cell_steps_; }

  bool step() override {
    if (status() != RunStatus::Running) return false;
    const double dt = n_.dt;
    double t0 = wall_seconds();
    grow(dt);
    double t1 = wall_seconds();
    growth_seconds_ += t1 - t0;
    if (!move(dt)) return false;
    t0 = wall_seconds();
    mechanics_seconds_ += t0 - t1;
    if (n_.freeze) freeze(dt);
    divide();
    time_ += dt;
    ++steps_;
    const double bound = field_.length() - n_.domain_margin;
    if (front() >= bound)
      return finish(format("the front reached the domain bound x = %.6g um (the grid's end minus domain_margin) at t = %.6g h",
                        bound, time_));
    return true;
  }

  Metrics measure() override {
    Metrics m;
    m.step = steps_;
    m.time = time_;
    m.cells = cell_count();
    m.frozen_cells = static_cast<std::int64_t>(frozen_);
    m.biomass = biomass();
    m.nutrient_consumed = field_.consumed();
    m.front_position = front();
    m.speed = speed_.add(time_, m.front_position, 10 * cfg_.output.metrics_interval);
    double hmax = 0, hsum = 0;
    std::int64_t touching = 0;
    for (std::size_t i = 0; i + 1 < x_.size(); ++i) {
      const double h = overlap(i) / p_.diameter;
      if (h > 0) { hmax = std::max(hmax, h); hsum += h; ++touching; }
    }
    m.max_overlap = hmax;
    m.mean_overlap = touching ? hsum / touching : 0.0;
    // Biomass per length over [0.3, 0.7] x the front position, in units of rho0 = d: behind the
    // active layer it must approach 1 / beta (MODEL.md section 4) when beta < 1. (The back
    // holds the initial colony, fed while it was small.)
    const double lo = 0.3 * front(), hi = 0.7 * front();
    double mass = 0;
    for (std::size_t i = 0; i < x_.size(); ++i) {
      const double a = std::max(lo, x_[i] - 0.5 * len_[i]), b = std::min(hi, x_[i] + 0.5 * len_[i]);
      if (b > a) mass += (b - a) * p_.diameter;  // the part of the rod inside the window
    }
    // Overlapping rods each count in full: the line density is the sum over the rods.
    m.packing_fraction = hi > lo ? mass / ((hi - lo) * p_.diameter * p_.rho0) : 0.0;
    double active = 0;
    for (std::size_t i = 0; i < x_.size(); ++i) active += p_.monod(field_.sample(x_[i])) * len_[i] * p_.diameter;
    m.active_layer_width = active / (p_.monod(p_.c0) * p_.diameter * p_.rho0);
    m.dt = n_.dt;
    m.beta = p_.beta();
    return m;
  }

  void write_metadata(ResultWriter& w) const override { w.write_metadata(cfg_, 0.0, 1, field_.length()); }

  void write_snapshot(ResultWriter& w) const override {
    Cells c;
    std::vector<double> nut(x_.size()), rate(x_.size());
    for (std::size_t i = 0; i < x_.size(); ++i) {
      c.add(x_[i], 0.0, 1.0, 0.0, len_[i], len_[i] * p_.diameter, ldiv_[i], id_[i], lineage_[i]);
      c.frozen.back() = i < frozen_ ? 1 : 0;
      nut[i] = field_.sample(x_[i]);
      rate[i] = i < frozen_ ? 0.0 : p_.phi * p_.monod(nut[i]);
    }
    w.append_cells(steps_, time_, c, 0.0, 1, nut, rate);
    if (cfg_.output.nutrient_snapshots) {
      w.append_field_1d("c", steps_, time_, field_.values(), field_.spacing(), "");
      std::vector<double> rho(field_.size(), 0.0);
      for (std::size_t i = 0; i < x_.size(); ++i) {
        const Field1D::Weights wt = field_.weights(x_[i]);
        const double m = len_[i] * p_.diameter / field_.spacing();
        rho[wt.i0] += wt.w0 * m;
        if (wt.i0 + 1 < field_.size()) rho[wt.i0 + 1] += (1 - wt.w0) * m;
      }
      w.append_field_1d("rho", steps_, time_, rho, field_.spacing(), "");
    }
  }

  void save_state(StateWriter& w) const override {
    w.put("model", static_cast<std::int32_t>(cfg_.scene));
    field_.save(w);
    const_cast<Agents1D&>(*this).state(w);  // the writer only reads
    speed_.save(w, "speed");
  }

  void load_state(StateReader& r) override {
    std::int32_t model = -1;
    r.get("model", model);
    if (model != static_cast<std::int32_t>(cfg_.scene)) throw StateError("checkpoint state: of another scene than agents1d");
    field_.load(r);
    state(r);
    speed_.load(r, "speed");
    r.done();
    if (len_.size() != x_.size() || ldiv_.size() != x_.size() || id_.size() != x_.size() || lineage_.size() != x_.size() ||
        frozen_ > x_.size())
      throw StateError("checkpoint state: the cell arrays differ in length");
  }

  // The fields a state holds, in order, for a StateWriter or a StateReader.
  template <class Archive>
  void state(Archive& a) {
    a.io("x", x_); a.io("len", len_); a.io("ldiv", ldiv_); a.io("old", old_);
    a.io("id", id_); a.io("lineage", lineage_);
    a.io("frozen", frozen_); a.io("next_id", next_id_); a.io("steps", steps_); a.io("newton", newton_);
    a.io("time", time_); a.io("cell_steps", cell_steps_); a.io("esd", esd_);
  }

  std::vector<std::pair<std::string, double>> timing() const override {
    return {{"growth_seconds", growth_seconds_}, {"mechanics_seconds", mechanics_seconds_},
            {"newton_iterations", static_cast<double>(newton_)}};
  }

 private:
  double front() const { return x_.empty() ? 0.0 : x_.back() + 0.5 * len_.back(); }
  double biomass() const {
    double m = 0;
    for (double l : len_) m += l * p_.diameter;
    return m;
  }
  double overlap(std::size_t i) const {  // between i and i + 1, um
    return (x_[i] + 0.5 * len_[i]) - (x_[i + 1] - 0.5 * len_[i + 1]);
  }

  void grow(double dt) {
    const int nodes = field_.size();
    const double h = field_.spacing(), d = p_.diameter;
    std::fill(deposit_.begin(), deposit_.end(), 0.0);
    weights_.resize(x_.size());
    for (std::size_t i = frozen_; i < x_.size(); ++i) {
      weights_[i] = field_.weights(x_[i]);
      const double m = len_[i] * d;
      deposit_[weights_[i].i0] += weights_[i].w0 * m;
      if (weights_[i].i0 + 1 < nodes) deposit_[weights_[i].i0 + 1] += (1 - weights_[i].w0) * m;
    }
    const std::vector<double>& c = field_.values();
    for (int j = 0; j < nodes; ++j) sink_[j] = p_.k * deposit_[j] / (h * (p_.c_half + c[j]));
    field_.step(dt, sink_, taken_);
    const double yield = p_.phi / p_.k;
    for (std::size_t i = frozen_; i < x_.size(); ++i) {
      const Field1D::Weights& wt = weights_[i];
      const double m = len_[i] * d;
      double u = 0;
      if (deposit_[wt.i0] > 0) u += taken_[wt.i0] * (wt.w0 * m / deposit_[wt.i0]);
      if (wt.i0 + 1 < nodes && deposit_[wt.i0 + 1] > 0) u += taken_[wt.i0 + 1] * ((1 - wt.w0) * m / deposit_[wt.i0 + 1]);
      len_[i] = (m + yield * u) / d;
    }
  }

  // Net force on cell i (i >= frozen_) at positions y; fills the Jacobian row if asked.
  double force(const std::vector<double>& y, std::size_t i, double* dl, double* dd, double* du) const {
    double f = 0, jl = 0, jd = 0, ju = 0;
    if (i == 0) {
      const double h = 0.5 * len_[0] - y[0];  // the wall at x = 0
      if (h > 0) { f += esd_ * h * std::sqrt(h); jd -= 1.5 * esd_ * std::sqrt(h); }
    } else {
      const double h = (y[i - 1] + 0.5 * len_[i - 1]) - (y[i] - 0.5 * len_[i]);
      if (h > 0) {
        const double k = 1.5 * esd_ * std::sqrt(h);
        f += esd_ * h * std::sqrt(h);
        jd -= k;
        jl += k;
      }
    }
    if (i + 1 < y.size()) {
      const double h = (y[i] + 0.5 * len_[i]) - (y[i + 1] - 0.5 * len_[i + 1]);
      if (h > 0) {
        const double k = 1.5 * esd_ * std::sqrt(h);
        f -= esd_ * h * std::sqrt(h);
        jd -= k;
        ju += k;
      }
    }
    if (dl) { *dl = jl; *dd = jd; *du = ju; }
    return f;
  }

  bool move(double dt) {
    const std::size_t n = x_.size(), f0 = frozen_;
    old_ = x_;
    cell_steps_ += static_cast<double>(n - f0);
    if (n_.integrator != IntegratorKind::ImplicitEuler) {
      for (std::size_t i = f0; i < n; ++i) x_[i] = old_[i] + dt * force(old_, i, nullptr, nullptr, nullptr) / (p_.zeta * len_[i]);
    } else {
      const std::size_t m = n - f0;
      lo_.assign(m, 0.0); di_.assign(m, 0.0); up_.assign(m, 0.0); r_.assign(m, 0.0);
      bool ok = false;
      for (int it = 0; it < 50; ++it) {
        double worst = 0;
        for (std::size_t i = f0; i < n; ++i) {
          double jl, jd, ju;
          const double mob = dt / (p_.zeta * len_[i]);
          const double f = force(x_, i, &jl, &jd, &ju);
          const std::size_t k = i - f0;
          r_[k] = -(x_[i] - old_[i] - mob * f);
          lo_[k] = k > 0 ? -mob * jl : 0.0;
          di_[k] = 1.0 - mob * jd;
          up_[k] = -mob * ju;
          worst = std::max(worst, std::fabs(r_[k]));
        }
        ++newton_;
        if (worst <= n_.newton_tolerance * p_.diameter) { ok = true; break; }
        solve_tridiagonal(lo_, di_, up_, r_, static_cast<int>(m));
        for (std::size_t k = 0; k < m; ++k) x_[f0 + k] += r_[k];
      }
      if (!ok)
        return fail(format("implicit_euler: Newton did not converge in 50 iterations at t = %.6g h (dt = %.4g h)",
                        time_, dt));
    }
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(x_[i])) return fail(format("non-finite cell position at t = %.6g h", time_));
    for (std::size_t i = 0; i + 1 < n; ++i) {
      // On a line a rod may overlap its neighbour by more than d (the bulk is squeezed to
      // rho0 / beta: h = l (1 - beta)); the chain model (nearest neighbours only) breaks when
      // two centres come close to crossing, so the bound is on h / ((l_i + l_(i+1)) / 2).
      const double reach = 0.5 * (len_[i] + len_[i + 1]);
      if (overlap(i) > n_.max_overlap * reach)
        return fail(format("overlap h = %.4g um exceeds numerics.max_overlap x (l_i + l_j) / 2 = %.4g um at t = %.6g h (step %lld)",
                        overlap(i), n_.max_overlap * reach, time_, static_cast<long long>(steps_)));
    }
    return true;
  }

  void divide() {
    bool any = false;
    for (std::size_t i = frozen_; i < x_.size(); ++i) any = any || len_[i] >= ldiv_[i];
    if (!any) return;
    std::vector<double> x, l, ld;
    std::vector<std::int64_t> id, lin;
    x.reserve(x_.size() + 8); l.reserve(x_.size() + 8); ld.reserve(x_.size() + 8); id.reserve(x_.size() + 8);
    lin.reserve(x_.size() + 8);
    for (std::size_t i = 0; i < x_.size(); ++i) {
      if (i < frozen_ || len_[i] < ldiv_[i]) {
        x.push_back(x_[i]); l.push_back(len_[i]); ld.push_back(ldiv_[i]); id.push_back(id_[i]);
        lin.push_back(lineage_[i]);
        continue;
      }
      const double half = 0.5 * len_[i];
      for (int s = -1; s <= 1; s += 2) {
        const std::int64_t nid = next_id_++;
        x.push_back(x_[i] + 0.5 * s * half);
        l.push_back(half);
        ld.push_back(division_length(p_, cfg_.seed, nid));
        id.push_back(nid);
        lin.push_back(lineage_[i]);
      }
    }
    x_.swap(x); len_.swap(l); ldiv_.swap(ld); id_.swap(id); lineage_.swap(lin);
  }

  void freeze(double dt) {
    const double f0 = p_.monod(p_.c0);
    // old_ holds the positions before this step's move (divisions come after freezing).
    while (frozen_ + 1 < x_.size() && frozen_ < old_.size()) {
      const std::size_t i = frozen_;
      const double g = p_.monod(field_.sample(x_[i])) / f0;
      const double v = std::fabs(x_[i] - old_[i]) / dt;
      if (g >= n_.freeze_growth || v >= n_.freeze_speed || len_[i] >= ldiv_[i]) break;
      ++frozen_;
    }
  }

  RunConfig cfg_;
  PhysicsParams p_;
  Numerics n_;
  Field1D field_;
  std::vector<double> x_, len_, ldiv_, old_;
  std::vector<std::int64_t> id_;
  std::vector<std::int64_t> lineage_;  // the founding cell's id
  std::vector<double> sink_, deposit_, taken_, lo_, di_, up_, r_;
  std::vector<Field1D::Weights> weights_;
  std::size_t frozen_ = 0;
  std::int64_t next_id_ = 0, steps_ = 0, newton_ = 0;
  double time_ = 0, cell_steps_ = 0, biomass_initial_ = 0, esd_ = 0;
  double growth_seconds_ = 0, mechanics_seconds_ = 0;
  TrailingSpeed speed_;
};

}  // namespace

std::unique_ptr<Model> make_agents1d(const RunConfig& c) { return std::make_unique<Agents1D>(c); }

}  // namespace colony
