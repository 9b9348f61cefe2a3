// strip2d: a strip of width W, periodic across x, grown from a line of cells lying on a wall at
// y = 0. The nutrient window and the integrated region move with the front: cells deeper than
// freeze_depth behind the mean front are frozen (kept as immobile obstacles, no growth), and
// those deeper still, below a backing layer of frozen cells, are dropped (their biomass is
// still counted).
#include <algorithm>
#include <cmath>

#include "engine/agents2d/growth.hpp"
#include "engine/core/rng.hpp"
#include "engine/scenes/front_outline.hpp"
#include "engine/scenes/scene.hpp"

namespace colony {

namespace {

class StripScene final : public Scene {
 public:
  explicit StripScene(const RunConfig& c) : cfg_(c), p_(c.physics), n_(c.numerics) {}

  double period_x() const override { return p_.width; }
  Wall wall() const override { return {true, 0.0}; }

  void initial_cells(Cells& cells, std::int64_t& next_id) const override {
    const double d = p_.diameter, W = p_.width;
    struct Seed { double l, ldiv; std::int64_t id; };
    std::vector<Seed> line;
    double used = 0;
    for (std::uint64_t k = 0;; ++k) {
      const std::int64_t id = next_id;
      const double ldiv = division_length(p_, cfg_.seed, id);
      const double lbirth = rod_length_from_area(0.5 * rod_area(ldiv, d), d);
      const double phase = random_uniform(cfg_.seed, RngStream::InitialState, k);
      const double l = lbirth + phase * (ldiv - lbirth);
      if (used + l > W) break;
      line.push_back({l, ldiv, id});
      ++next_id;
      used += l;
    }
    // Spread the leftover as equal gaps so that the line is uniform across the period.
    const double gap = (W - used) / std::max<std::size_t>(line.size(), 1);
    double cursor = 0.5 * gap;
    for (const Seed& s : line) {
      cells.add(cursor + 0.5 * s.l, 0.5 * d, 1.0, 0.0, s.l, rod_area(s.l, d), s.ldiv, s.id);
      cursor += s.l + gap;
    }
  }

  void initial_field(NutrientField& field, const Cells&) const override {
    const int ny = static_cast<int>(std::ceil((p_.diameter + n_.nutrient_ahead) / n_.grid_spacing));
    field.init_strip(p_.width, n_.grid_spacing, 0.0, ny, p_.c0, p_.D);
  }

  void follow_front(NutrientField& field, const FrontProfile& front) const override {
    const double h = field.spacing();
    const double need = front.max + n_.nutrient_ahead;
    const int add = need > field.y_hi() ? static_cast<int>(std::ceil((need - field.y_hi()) / h)) : 0;
    const int keep = static_cast<int>(std::ceil((n_.nutrient_ahead + n_.freeze_depth) / h)) + 4;
    const int drop = std::max(0, field.ny() + add - keep);
    if (add > 0 || drop > 0) field.move_strip(add, drop);
  }

  std::size_t freeze_behind(Cells& c, const FrontProfile& front,
                            std::vector<std::uint8_t>& drop, std::size_t& frozen) const override {
    const double line = front.mean - n_.freeze_depth;
    const double backing = 3.0 * p_.l_max() * (1.0 + p_.division_noise);
    std::size_t n_drop = 0;
    drop.assign(c.size(), 0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      const double top = c.y[i] + 0.5 * (c.length[i] - p_.diameter) * std::fabs(c.uy[i]) + 0.5 * p_.diameter;
      if (top < line && !c.frozen[i]) {
        c.frozen[i] = 1;
        c.frozen_overlap[i] = 1e300;  // deep behind the front: never woken, dropped later
        ++frozen;
      }
      if (c.frozen[i] && top < line - backing) { drop[i] = 1; ++n_drop; }
    }
    return n_drop;
  }

  FrontProfile measure_front(const Cells& c, const CellView&) const override {
    // h(x): the highest point of any cell's outline in each bin of width ~d across the strip.
    const double W = p_.width, d = p_.diameter;
    const int nb = std::max(1, static_cast<int>(W / d));
    FrontOutline bins(FrontOutline::Frame::Cartesian, 0.0, W / nb, nb, true);
    for (std::size_t i = 0; i < c.size(); ++i) bins.add_capsule(c.x[i], c.y[i], c.ux[i], c.uy[i], c.length[i], d);
    FrontProfile f;
    for (int k = 0; k < bins.bins(); ++k)
      if (const double v = bins.heights()[k]; v != FrontOutline::kEmpty) {
        f.height.push_back(v);
        f.coordinate.push_back(bins.centre(k));
      }
    f.finish();
    return f;
  }

  double front_length(const FrontProfile&) const override { return p_.width; }

  double packing_fraction(const Cells& c, const CellView&, const FrontProfile& front) const override {
    double ymin = 1e300;
    for (std::size_t i = 0; i < c.size(); ++i) ymin = std::min(ymin, c.y[i]);
    const double lo = std::max(front.mean - n_.freeze_depth + 2 * p_.l_max(), ymin);
    const double hi = front.mean - 2 * p_.l_max();
    if (c.size() == 0) return 0;
    if (hi - lo < 2 * p_.diameter) {
      double m = 0;
      for (double v : c.mass) m += v;
      return front.mean > 0 ? m / (p_.width * front.mean) : 0.0;
    }
    double m = 0;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (c.y[i] >= lo && c.y[i] < hi) m += c.mass[i];
    return m / (p_.width * (hi - lo));
  }

 private:
  RunConfig cfg_;
  PhysicsParams p_;
  Numerics n_;
};

}  // namespace

std::unique_ptr<Scene> make_strip_scene(const RunConfig& c) { return std::make_unique<StripScene>(c); }

}  // namespace colony
