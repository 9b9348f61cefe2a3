// vertical2d: a colony in the vertical xz plane (engine y is z), grown from one cell lying on
// the substrate z = 0, with Hertz repulsion from the substrate, cell-cell and cell-substrate
// adhesion (Adhesion in contact_forces.hpp) and the nutrient in the agar z < 0 only
// (NutrientField::Geometry::Agar). By default (params.uptake = contact) only the cells that touch
// the agar eat, from the surface beneath their lowest point, and only they feel the substrate's
// friction zeta; the others feel free_drag x zeta. The agar has c = c0 on its sides and bottom,
// kept agar_margin beyond the colony's edges and below the surface, and extended as it spreads
// (docs/MODEL_NOTES.md, "The vertical colony").
//
// The front is the colony's footprint: front_position is its radius (half the distance between
// the outermost tips along x); the profile is the top surface height per bin of width d, and
// roughness is that surface's mean square deviation.
#include <algorithm>
#include <cmath>

#include "engine/agents2d/growth.hpp"
#include "engine/scenes/front_outline.hpp"
#include "engine/scenes/scene.hpp"

namespace colony {

namespace {

class VerticalScene final : public Scene {
 public:
  explicit VerticalScene(const RunConfig& c) : cfg_(c), p_(c.physics), n_(c.numerics) {}

  double period_x() const override { return 0.0; }
  Wall wall() const override { return {true, 0.0}; }

  void initial_cells(Cells& cells, std::int64_t& next_id) const override {
    const double d = p_.diameter;
    const std::int64_t id = next_id++;
    const double ldiv = division_length(p_, cfg_.seed, id);
    const double l = rod_length_from_area(0.5 * rod_area(ldiv, d), d);
    cells.add(0.0, 0.5 * d, 1.0, 0.0, l, rod_area(l, d), ldiv, id);
  }

  void initial_field(NutrientField& field, const Cells&) const override {
    const double half = p_.l_max() + margin();
    const int nx = 2 * static_cast<int>(std::ceil(half / n_.grid_spacing));
    const int ny = static_cast<int>(std::ceil(margin() / n_.grid_spacing));
    field.init_agar(-0.5 * nx * n_.grid_spacing, nx, ny, n_.grid_spacing, p_.c0, p_.D, p_.uptake_height);
    if (p_.contact_uptake) field.set_contact_uptake(p_.diameter, p_.adhesion_range);
  }

  void follow_front(NutrientField& field, const FrontProfile& front) const override {
    const double have = std::min(std::min(-field.x_lo(), field.x_hi()), -field.y_lo());
    field.extend_box_to(have, front.max + margin());
  }

  // Friction: cells touching the agar feel zeta, the rest free_drag x zeta.
  bool free_drag(const Cells& c, std::vector<double>& drag) const override {
    if (p_.free_drag >= 1) return false;
    const std::size_t n = c.size();
    drag.resize(n);
    const double r = 0.5 * p_.diameter, reach = p_.adhesion_range;
    for (std::size_t i = 0; i < n; ++i) {
      const double low = c.y[i] - 0.5 * (c.length[i] - p_.diameter) * std::fabs(c.uy[i]) - r;
      // The uptake's test too (NutrientField::cell_stencil: the lower end disk's centre below
      // d/2 + range): the cells that eat are the cells that feel the agar.
      drag[i] = low < reach ? 1.0 : p_.free_drag;
    }
    return true;
  }

  std::size_t freeze_behind(Cells& c, const FrontProfile&, std::vector<std::uint8_t>& drop, std::size_t&) const override {
    drop.assign(c.size(), 0);
    return 0;
  }

  FrontProfile measure_front(const Cells& c, const CellView&) const override {
    const double d = p_.diameter;
    double lo = 1e300, hi = -1e300;
    for (std::size_t i = 0; i < c.size(); ++i) {
      const double a = 0.5 * (c.length[i] - d) * std::fabs(c.ux[i]) + 0.5 * d;
      lo = std::min(lo, c.x[i] - a);
      hi = std::max(hi, c.x[i] + a);
    }
    FrontProfile f;
    if (c.size() == 0) return f;
    const int nb = std::max(1, static_cast<int>(std::ceil((hi - lo) / d)));
    FrontOutline top(FrontOutline::Frame::Cartesian, lo, d, nb, false);
    for (std::size_t i = 0; i < c.size(); ++i) top.add_capsule(c.x[i], c.y[i], c.ux[i], c.uy[i], c.length[i], d);
    f.height = top.heights();
    for (double& h : f.height) h = std::max(h, 0.0);  // a bin no cell reaches: the substrate
    for (int k = 0; k < top.bins(); ++k) f.coordinate.push_back(top.centre(k));
    f.finish();  // roughness of the top surface
    f.mean = 0.5 * (hi - lo);
    f.max = std::max(-lo, hi);
    return f;
  }

  double front_length(const FrontProfile&) const override { return 2.0; }  // two edges

  double packing_fraction(const Cells& c, const CellView&, const FrontProfile& front) const override {
    double m = 0, area = 0;
    for (double v : c.mass) m += v;
    for (double h : front.height) area += h * p_.diameter;
    return area > 0 ? m / area : 0.0;
  }

 private:
  // How far the agar reaches past the edges and below the surface.
  double margin() const { return std::max(n_.nutrient_ahead, p_.agar_margin); }

  RunConfig cfg_;
  PhysicsParams p_;
  Numerics n_;
};

}  // namespace

std::unique_ptr<Scene> make_vertical_scene(const RunConfig& c) { return std::make_unique<VerticalScene>(c); }

}  // namespace colony
