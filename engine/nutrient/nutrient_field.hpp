// The nutrient c(x, y) on a uniform cell-centred finite-volume grid.
//
//   dc/dt = D lap c - k f(c) rho
//
// Uptake is not a field term here: each cell draws k f(c_i) m_i dt from the grid with the same
// bilinear weights that interpolate c_i (take_uptake), so that what cells eat is exactly what
// the grid loses. Diffusion is backward Euler split by direction (locally one-dimensional):
// unconditionally stable and positivity-preserving, so it never limits the mechanics step, and
// each sweep is a direct tridiagonal solve, so it conserves mass to rounding. Everything that
// enters or leaves the grid is tallied (boundary flux from the c = c0 reservoir, rows added or
// dropped as the window moves), which is what makes the P10 conservation check exact:
//   nutrient consumed = initial + supplied - removed - total().
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "engine/output/state_archive.hpp"

namespace colony {

class NutrientField {
 public:
  enum class Geometry {
    Strip,  // x periodic over [0, width); Neumann (no flux) below, Dirichlet c0 above
    Box,    // Dirichlet c0 on all four faces
    Agar,   // vertical2d: the agar below the surface y = 0; Dirichlet c0 on the sides and
            // below, no flux through the surface except what the cells above take from it
  };

  // Node index -1: the c0 reservoir beyond a Dirichlet face; -2: outside, depleted (c = 0).
  static constexpr std::int32_t kReservoir = -1;
  static constexpr std::int32_t kDepleted = -2;
  struct Stencil {
    std::int32_t node[4];
    double w[4];
  };

  void init_strip(double width, double spacing, double y_lo, int ny, double c0, double D);
  void init_box(double x_lo, double y_lo, int nx, int ny, double spacing, double c0, double D);
  // The agar [x_lo, x_lo + nx h] x [-ny h, 0]. A cell whose centre is less than uptake_height
  // above the surface takes its nutrient from the surface row beneath its centre (linear
  // weights along x); cells higher up get none (infinity: every cell eats).
  void init_agar(double x_lo, int nx, int ny, double spacing, double c0, double D,
                 double uptake_height = HUGE_VAL);
  // Agar, uptake by contact: a cell takes its nutrient from the surface beneath its lowest
  // point, and only while that point is within `range` of the surface (the cell touches it).
  void set_contact_uptake(double diameter, double range);

  Stencil stencil(double x, double y) const;
  // The stencil a cell eats through: stencil(centre) in every geometry but the agar with
  // uptake by contact, where it is the surface beneath the rod's lowest point.
  Stencil cell_stencil(double x, double y, double ux, double uy, double length) const;
  double sample(const Stencil& s) const;

  // demand[i]: nutrient that cell i asks for this step (c um^2). granted[i]: what it gets. Where
  // the demand on a grid cell would exceed its content, every request on it is scaled down
  // (so c >= 0 always); the reservoir grants everything.
  // Quasi-static fields (after solve_steady) grant every demand without touching the grid: the
  // steady state is the one in which the boundary supplies what the cells take, continuously
  // (taking it from the grid between solves would starve the cells of that supply).
  void take_uptake(const std::vector<Stencil>& stencils, const std::vector<double>& demand,
                   std::vector<double>& granted);

  void diffuse(double dt);

  // Quasi-static (strip only): replaces c by the steady state, in the frame of a front moving
  // at `speed` (um/h) along +y, of
  //   D lap c + v dc/dy = sum_i w_i rate_i f(c_i) / h^2,   f(c) = c / (c_half + c),
  // the field a rigidly translating front carries with it (lab frame: dc/dt = -v dc/dy). The
  // same finite volumes as diffuse(): periodic in x, c0 at the top face; the bottom face lets
  // the advected nutrient out (it is what move_strip drops behind the front). Advection is
  // central while the cell Peclet number v h / D <= 2 (second order, still an M-matrix),
  // upwind beyond. rate_i = k m_i for a cell that eats, 0 otherwise; the uptake is the same
  // bilinear stencil that interpolates c_i. Newton with the exact Jacobian, each linear solve
  // by BiCGSTAB preconditioned with the exact solve of each grid column, warm-started from
  // the current field; stops when the largest update is below tolerance x c0. Whatever the solve
  // changes in the grid is counted as supplied: the quasi-static field has no budget of its own.
  struct SteadySolve {
    int newton_iterations = 0;
    int linear_iterations = 0;
    double last_update = 0;  // largest |delta c| / c0 of the last Newton update
    bool converged = false;
  };
  SteadySolve solve_steady(const std::vector<Stencil>& stencils, const std::vector<double>& rate, double c_half,
                           double speed, double tolerance);

  // Strip: adds `add` rows of c0 at the top and drops `drop` rows at the bottom.
  void move_strip(int add, int drop);
  // Box: adds `margin` grid cells of c0 on every side; agar: on both sides and below.
  void extend_box(int margin);
  // Box or agar whose c0 faces are `have` um from the colony: extends it so that they are at
  // least `need` um away, by a quarter of its size more, so that extensions stay rare.
  void extend_box_to(double have, double need);

  double total() const;      // sum of c h^2 over the grid
  double initial() const { return initial_; }
  double supplied() const { return supplied_; }  // from the reservoir, cumulative
  double removed() const { return removed_; }    // left behind with dropped rows, cumulative
  double consumed() const { return initial_ + supplied_ - removed_ - total(); }

  Geometry geometry() const { return geometry_; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double spacing() const { return h_; }
  double x_lo() const { return x_lo_; }
  double y_lo() const { return y_lo_; }
  double y_hi() const { return y_lo_ + ny_ * h_; }
  double x_hi() const { return x_lo_ + nx_ * h_; }
  double c0() const { return c0_; }
  const std::vector<double>& values() const { return c_; }  // row-major, c[iy * nx + ix]

  // The field's state, exactly (checkpoints); the geometry and constants come from the config.
  void save(StateWriter& w) const;
  void load(StateReader& r);

 private:
  void sweep_x(double r);
  void sweep_y(double r);

  Geometry geometry_ = Geometry::Strip;
  int nx_ = 0, ny_ = 0;
  double h_ = 1, x_lo_ = 0, y_lo_ = 0, c0_ = 1, D_ = 1;
  double uptake_height_ = HUGE_VAL;  // agar only
  bool contact_uptake_ = false;      // agar only
  double diameter_ = 1;
  bool quasi_static_ = false;        // set by solve_steady
  std::vector<double> c_, demand_, reservoir_part_;
  std::vector<std::int32_t> touched_;
  double initial_ = 0, supplied_ = 0, removed_ = 0;
  std::vector<double> work_a_, work_b_;
  std::vector<double> row_inflow_;  // sweep_x: each row's inflow, summed in row order
};

inline NutrientField::Stencil NutrientField::cell_stencil(double x, double y, double ux, double uy, double length) const {
  if (!contact_uptake_) return stencil(x, y);
  // The end disk nearer the surface: its centre is d/2 above the lowest point, which touches
  // the agar when that centre is below d/2 + range (= uptake_height_).
  const double a = 0.5 * (length - diameter_), sgn = uy >= 0 ? -1.0 : 1.0;
  return stencil(x + sgn * a * ux, y + sgn * a * uy);
}

// Inline: called for every cell every step.
inline NutrientField::Stencil NutrientField::stencil(double x, double y) const {
  Stencil s;
  if (geometry_ == Geometry::Agar) {
    if (y >= uptake_height_) {
      for (int k = 0; k < 4; ++k) { s.node[k] = kDepleted; s.w[k] = 0.25; }
      return s;
    }
    const double gx = (x - x_lo_) / h_ - 0.5;
    const double fx0 = std::floor(gx), tx = gx - fx0;
    const long ix0 = static_cast<long>(fx0);
    const std::size_t top = static_cast<std::size_t>(ny_ - 1) * nx_;
    for (int a = 0; a < 2; ++a) {
      const long ix = ix0 + a;
      s.node[a] = ix < 0 || ix >= nx_ ? kReservoir : static_cast<std::int32_t>(top + ix);
      s.w[a] = a == 0 ? 1 - tx : tx;
      s.node[a + 2] = kDepleted;
      s.w[a + 2] = 0.0;
    }
    return s;
  }
  const bool strip = geometry_ == Geometry::Strip;
  if (y < y_lo_ && strip) {  // behind the window: nutrient long gone
    for (int k = 0; k < 4; ++k) { s.node[k] = kDepleted; s.w[k] = 0.25; }
    return s;
  }
  const double gx = (x - x_lo_) / h_ - 0.5, gy = (y - y_lo_) / h_ - 0.5;
  const double fx0 = std::floor(gx), fy0 = std::floor(gy);
  const double tx = gx - fx0, ty = gy - fy0;
  const long ix0 = static_cast<long>(fx0), iy0 = static_cast<long>(fy0);
  const double wx[2] = {1 - tx, tx}, wy[2] = {1 - ty, ty};
  for (int b = 0; b < 2; ++b) {
    long iy = iy0 + b;
    for (int a = 0; a < 2; ++a) {
      long ix = ix0 + a;
      const int k = 2 * b + a;
      s.w[k] = wx[a] * wy[b];
      bool reservoir = false;
      if (strip) {
        ix %= nx_;
        if (ix < 0) ix += nx_;
        if (iy < 0) iy = 0;  // no-flux face: mirror
        if (iy >= ny_) reservoir = true;
      } else {
        reservoir = ix < 0 || ix >= nx_ || iy < 0 || iy >= ny_;
      }
      s.node[k] = reservoir ? kReservoir : static_cast<std::int32_t>(iy * nx_ + ix);
    }
  }
  return s;
}

inline double NutrientField::sample(const Stencil& s) const {
  double c = 0;
  for (int k = 0; k < 4; ++k) {
    const std::int32_t n = s.node[k];
    c += s.w[k] * (n >= 0 ? c_[n] : (n == kReservoir ? c0_ : 0.0));
  }
  return c;
}

}  // namespace colony
