// radial2d: a circular colony grown from one cell on an open plane. The nutrient grid is a
// square with c = c0 on its faces, extended whenever the colony's edge comes within
// nutrient_ahead of a face.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <omp.h>

#include "engine/agents2d/growth.hpp"
#include "engine/core/parallel.hpp"
#include "engine/core/rng.hpp"
#include "engine/scenes/front_outline.hpp"
#include "engine/scenes/scene.hpp"

namespace colony {

namespace {

class RadialScene final : public Scene {
 public:
  explicit RadialScene(const RunConfig& c) : cfg_(c), p_(c.physics), n_(c.numerics) {}

  double period_x() const override { return 0.0; }
  Wall wall() const override { return {false, 0.0}; }

  void initial_cells(Cells& cells, std::int64_t& next_id) const override {
    const double d = p_.diameter;
    const std::int64_t id = next_id++;
    const double ldiv = division_length(p_, cfg_.seed, id);
    const double l = rod_length_from_area(0.5 * rod_area(ldiv, d), d);
    const double theta = 2 * std::numbers::pi * random_uniform(cfg_.seed, RngStream::InitialState, 0);
    cells.add(0.0, 0.0, std::cos(theta), std::sin(theta), l, rod_area(l, d), ldiv, id);
  }

  void initial_field(NutrientField& field, const Cells&) const override {
    const double half = p_.l_max() + n_.nutrient_ahead;
    const int n = 2 * static_cast<int>(std::ceil(half / n_.grid_spacing));
    field.init_box(-0.5 * n * n_.grid_spacing, -0.5 * n * n_.grid_spacing, n, n, n_.grid_spacing,
                   p_.c0, p_.D);
  }

  void follow_front(NutrientField& field, const FrontProfile& front) const override {
    const double have = std::min(std::min(-field.x_lo(), field.x_hi()), std::min(-field.y_lo(), field.y_hi()));
    field.extend_box_to(have, front.max + n_.nutrient_ahead);
  }

  std::size_t freeze_behind(Cells& c, const FrontProfile&, std::vector<std::uint8_t>& drop, std::size_t&) const override {
    drop.assign(c.size(), 0);
    return 0;
  }

  // A list bin (longest cell + skin) and a quarter: FrozenArchive restores a tile when a mobile
  // centre comes within one tile, archives it beyond two, and looks further if a build's bin
  // (a cell grown past its division length within a growth step) ever exceeds the tile.
  double archive_tile() const override {
    return n_.frozen_archive ? 1.25 * (p_.l_max() * (1 + p_.division_noise) + n_.skin) : 0.0;
  }

  FrontProfile measure_front(const Cells& c, const CellView& archived) const override {
    const double d = p_.diameter;
    // R(theta): the largest radius of any cell's outline per angular bin (FrontOutline).
    // Measured at every nutrient update, over a colony whose interior cannot reach the front:
    // a cheap first pass finds the outermost point, and only cells reaching past a cut inside
    // it (kInner of its radius, or kDepth diameters, whichever is nearer) are binned. That is
    // exact when every bin's maximum is past the cut (checked; otherwise all cells are
    // binned). The archived cells are passed over whole while their outer bound is inside
    // the cut. Both passes are threaded; the bins take maxima, so the result does not depend
    // on the thread count.
    constexpr double kInner = 0.8, kDepth = 25.0;
    const CellView parts[2] = {c.view(), archived};
    auto far_q = [d](const CellView& v, std::size_t i) {  // the squared radius of the cell's farther axis end
      const double a = 0.5 * (v.length[i] - d);
      const double x1 = v.x[i] + a * v.ux[i], y1 = v.y[i] + a * v.uy[i], x2 = v.x[i] - a * v.ux[i], y2 = v.y[i] - a * v.uy[i];
      return std::max(x1 * x1 + y1 * y1, x2 * x2 + y2 * y2);
    };
    double outer = 0;
    for (const CellView& v : parts) {
      const std::size_t n = v.n;
      if (n == 0 || v.outer <= outer) continue;  // no cell of v reaches past what is found
      double q_max = 0;
#pragma omp parallel for simd schedule(static) reduction(max : q_max) if (n >= kParallelMinItems)
      for (std::size_t i = 0; i < n; ++i) q_max = std::max(q_max, far_q(v, i));
      outer = std::max(outer, std::sqrt(q_max) + 0.5 * d);
    }
    const double cut = std::max(kInner * outer, outer - kDepth * d);
    // Skip a cell only when its outline is clearly inside the cut (rounding of q against hypot).
    const double skip_r = std::max(0.0, cut - 0.5 * d) * (1 - 1e-9);
    const double skip_q = skip_r * skip_r;
    const int nb = std::max(8, static_cast<int>(2 * std::numbers::pi * outer / d));
    const int T = omp_get_max_threads();
    const FrontOutline empty(FrontOutline::Frame::Polar, -std::numbers::pi, 2 * std::numbers::pi / nb, nb, true);
    for (int pass = 0; pass < 2; ++pass) {
      const bool all = pass == 1;
      std::vector<FrontOutline> part(T, empty);
      for (const CellView& v : parts) {
        const std::size_t n = v.n;
        if (!all && v.outer < skip_r) continue;
#pragma omp parallel if (n >= kParallelMinItems)
        {
          FrontOutline& mine = part[omp_get_thread_num()];
#pragma omp for schedule(static)
          for (std::size_t i = 0; i < n; ++i) {
            if (!all && far_q(v, i) < skip_q) continue;
            mine.add_capsule(v.x[i], v.y[i], v.ux[i], v.uy[i], v.length[i], d);
          }
        }
      }
      for (int t = 1; t < T; ++t) part[0].merge(part[t]);
      const std::vector<double>& h = part[0].heights();
      // Every bin's maximum past the cut: no skipped cell could have changed one.
      if (!all && !std::all_of(h.begin(), h.end(), [&](double v) { return v >= cut; })) continue;
      FrontProfile f;
      f.polar = true;
      for (int k = 0; k < part[0].bins(); ++k)
        if (h[k] != FrontOutline::kEmpty) {
          f.height.push_back(h[k]);
          f.coordinate.push_back(part[0].centre(k));
        }
      f.finish();
      return f;
    }
    return {};  // not reached: the second pass bins every cell
  }

  double front_length(const FrontProfile& front) const override {
    return 2 * std::numbers::pi * std::max(front.mean, p_.diameter);
  }

  double packing_fraction(const Cells& c, const CellView& archived, const FrontProfile& front) const override {
    double m = 0;
    const CellView parts[2] = {c.view(), archived};
    if (front.mean < 3 * p_.l_max()) {
      for (const CellView& v : parts)
        for (std::size_t i = 0; i < v.n; ++i) m += v.mass[i];
      return m / (std::numbers::pi * std::max(front.mean, p_.diameter) * std::max(front.mean, p_.diameter));
    }
    const double rc = 0.7 * front.mean;
    for (const CellView& v : parts)
      for (std::size_t i = 0; i < v.n; ++i)
        if (v.x[i] * v.x[i] + v.y[i] * v.y[i] < rc * rc) m += v.mass[i];
    return m / (std::numbers::pi * rc * rc);
  }

 private:
  RunConfig cfg_;
  PhysicsParams p_;
  Numerics n_;
};

}  // namespace

std::unique_ptr<Scene> make_radial_scene(const RunConfig& c) { return std::make_unique<RadialScene>(c); }

}  // namespace colony
