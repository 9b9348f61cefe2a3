#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "engine/nutrient/nutrient_field.hpp"

#include <omp.h>

namespace colony {
namespace {

TEST(NutrientField, DiffusionConservesWithBoundaryFluxTallied) {
  for (auto geo : {NutrientField::Geometry::Strip, NutrientField::Geometry::Box}) {
    NutrientField f;
    if (geo == NutrientField::Geometry::Strip) f.init_strip(20, 1, 0, 30, 1.0, 100);
    else f.init_box(-15, -15, 30, 30, 1.0, 1.0, 100);
    // Empty the interior: the reservoir refills it through the c0 faces.
    std::vector<NutrientField::Stencil> st;
    std::vector<double> demand, granted;
    for (int k = 0; k < 200; ++k) {
      st.push_back(f.stencil(-10 + 0.1 * k + (geo == NutrientField::Geometry::Strip ? 15 : 0), 5 + 0.05 * k));
      demand.push_back(3.0);
    }
    const double start = f.total();
    double eaten = 0;
    for (int it = 0; it < 50; ++it) {
      f.take_uptake(st, demand, granted);
      for (double g : granted) eaten += g;
      f.diffuse(0.01);
    }
    EXPECT_GT(f.supplied(), 0);
    EXPECT_GT(eaten, 0.5 * start);
    EXPECT_NEAR(f.consumed(), eaten, 1e-12 * start) << "geometry " << static_cast<int>(geo);
    for (double v : f.values()) { EXPECT_GE(v, 0); EXPECT_LE(v, 1.0 + 1e-12); }
  }
}

// The sweeps run threaded (rows, then blocks of columns): the field and the supply tally are
// the same bit for bit on one thread and two, for every geometry, on grids large enough to split
// (and with a column count that is not a multiple of the blocks).
TEST(NutrientField, SweepsAreBitIdenticalWithOneOrTwoThreads) {
  for (auto geo : {NutrientField::Geometry::Strip, NutrientField::Geometry::Box, NutrientField::Geometry::Agar}) {
    NutrientField f[2];
    for (int t = 0; t < 2; ++t) {
      omp_set_num_threads(t + 1);
      NutrientField& g = f[t];
      if (geo == NutrientField::Geometry::Strip) g.init_strip(123, 1, 0, 97, 1.0, 100);
      else if (geo == NutrientField::Geometry::Box) g.init_box(-61, -48, 123, 97, 1.0, 1.0, 100);
      else g.init_agar(-61, 123, 97, 1.0, 1.0, 100);
      std::vector<NutrientField::Stencil> st;
      std::vector<double> demand, granted;
      for (int k = 0; k < 3000; ++k) {
        const double x = -40 + 0.027 * k + (geo == NutrientField::Geometry::Box ? 0 : 61);
        st.push_back(g.stencil(x, 20 + 0.011 * k));
        demand.push_back(0.5 + 0.001 * (k % 7));
      }
      for (int it = 0; it < 20; ++it) {
        g.take_uptake(st, demand, granted);
        g.diffuse(0.003);
      }
    }
    omp_set_num_threads(2);
    ASSERT_EQ(f[0].values().size(), f[1].values().size());
    ASSERT_GT(f[0].values().size(), 10000u);
    for (std::size_t i = 0; i < f[0].values().size(); ++i) ASSERT_EQ(f[0].values()[i], f[1].values()[i]) << i;
    EXPECT_EQ(f[0].supplied(), f[1].supplied()) << "geometry " << static_cast<int>(geo);
    EXPECT_LT(f[0].total(), 123.0 * 97.0);  // the cells ate
  }
}

TEST(NutrientField, PeriodicModeDecaysAtTheBackwardEulerRate) {
  // A cos(2 pi x / W) mode in a tall strip: far from the c0 face it decays as
  // (1 + 4 r sin^2(pi h / W))^-n, first-order close to exp(-D q^2 t).
  const double W = 32, D = 10, dt = 0.05;
  NutrientField f;
  f.init_strip(W, 1, 0, 400, 1.0, D);
  auto& c = const_cast<std::vector<double>&>(f.values());
  for (int iy = 0; iy < f.ny(); ++iy)
    for (int ix = 0; ix < f.nx(); ++ix)
      c[iy * f.nx() + ix] = 1.0 + 0.1 * std::cos(2 * std::numbers::pi * (ix + 0.5) / W);
  const int steps = 20;
  for (int s = 0; s < steps; ++s) f.diffuse(dt);
  const double r = D * dt;
  const double lam = 4 * r * std::pow(std::sin(std::numbers::pi / W), 2);
  const double expect = 0.1 * std::pow(1 + lam, -steps);
  const double amp = c[5 * f.nx() + 0] - 1.0;  // row 5, near the no-flux face, far from the top
  EXPECT_NEAR(amp / std::cos(std::numbers::pi / W), expect, 1e-6);
  const double exact = 0.1 * std::exp(-D * std::pow(2 * std::numbers::pi / W, 2) * steps * dt);
  EXPECT_NEAR(expect, exact, 0.02 * exact);  // first order in dt, and the grid's own dispersion
}

TEST(NutrientField, SteadyStateIsC0WithoutUptake) {
  NutrientField f;
  f.init_box(0, 0, 20, 20, 1.0, 0.5, 50);
  auto& c = const_cast<std::vector<double>&>(f.values());
  for (double& v : c) v = 0;
  for (int s = 0; s < 200; ++s) f.diffuse(1.0);
  for (double v : f.values()) EXPECT_NEAR(v, 0.5, 1e-6);
  EXPECT_NEAR(f.supplied(), 0.5 * 400, 1e-6);
}

TEST(NutrientField, MovingWindowTalliesRowsInAndOut) {
  NutrientField f;
  f.init_strip(10, 1, 0, 10, 2.0, 10);
  const double t0 = f.total();
  f.move_strip(3, 5);
  EXPECT_EQ(f.ny(), 8);
  EXPECT_DOUBLE_EQ(f.y_lo(), 5.0);
  EXPECT_NEAR(f.supplied(), 3 * 10 * 2.0, 1e-12);
  EXPECT_NEAR(f.removed(), 5 * 10 * 2.0, 1e-12);
  EXPECT_NEAR(f.consumed(), 0.0, 1e-12 * t0);
}

// ---- the quasi-static solve ----

// Cells on a lattice filling y < top_of_colony, each eating at `rate` x f(c).
void colony_lattice(const NutrientField& f, double top_of_colony, double rate, std::vector<NutrientField::Stencil>& st,
                    std::vector<double>& r) {
  st.clear();
  r.clear();
  for (double y = 0.3; y < top_of_colony; y += 0.7)
    for (double x = 0.2; x < f.nx() * f.spacing(); x += 0.9) {
      st.push_back(f.stencil(x, y));
      r.push_back(rate);
    }
}

TEST(NutrientField, SteadySolveIsTheLimitOfTimeStepping) {
  // Without advection the quasi-static field must be where the time-stepped one settles
  // (uptake explicit, diffusion implicit: its fixed point solves the same discrete equations,
  // up to the direction splitting's cross term dt D^2 dxx dyy c: a small dt).
  const double D = 100, ch = 0.1;
  NutrientField qs, ts;
  qs.init_strip(20, 1, 0, 30, 1.0, D);
  ts.init_strip(20, 1, 0, 30, 1.0, D);
  std::vector<NutrientField::Stencil> st;
  std::vector<double> rate, demand, granted;
  colony_lattice(qs, 12, 5.0, st, rate);
  const NutrientField::SteadySolve r = qs.solve_steady(st, rate, ch, 0.0, 1e-10);
  ASSERT_TRUE(r.converged);
  EXPECT_LE(r.newton_iterations, 20) << r.linear_iterations << " linear";
  const double dt = 0.002;
  for (int it = 0; it < 30000; ++it) {  // 60 h, ~7 diffusion times of the 30 um column
    demand.resize(st.size());
    for (std::size_t i = 0; i < st.size(); ++i) {
      const double c = ts.sample(st[i]);
      demand[i] = rate[i] * c / (ch + c) * dt;
    }
    ts.take_uptake(st, demand, granted);
    ts.diffuse(dt);
  }
  double worst = 0, lo = 1;
  for (std::size_t k = 0; k < qs.values().size(); ++k) {
    worst = std::max(worst, std::fabs(qs.values()[k] - ts.values()[k]));
    lo = std::min(lo, qs.values()[k]);
  }
  EXPECT_LT(lo, 0.05);  // the colony is depleted: the test is not trivially c0
  EXPECT_LT(worst, 2e-3);
  // Discrete conservation of the steady state: what the c0 face lets in is what the cells eat.
  double in = 0, eaten = 0;
  for (int ix = 0; ix < qs.nx(); ++ix) in += 2 * D * (1.0 - qs.values()[(qs.ny() - 1) * qs.nx() + ix]);
  for (std::size_t i = 0; i < st.size(); ++i) {
    const double c = qs.sample(st[i]);
    eaten += rate[i] * c / (ch + c);
  }
  EXPECT_NEAR(in, eaten, 1e-6 * eaten);
}

TEST(NutrientField, SteadySolveInTheFrontFrameCarriesTheAdvectedProfile) {
  // A strongly eating colony below y_a = 4 um and the c0 face at Y = 40 um. Ahead of it the
  // front frame gives D c'' + v c' = 0: c = c0 (1 - exp(-v (y - y_a) / D)) / (1 - exp(-v (Y - y_a) / D)),
  // linear for v = 0 and saturating sooner the faster the front.
  const double D = 100, Y = 40;
  for (double v : {0.0, 20.0, 150.0}) {
    NutrientField f;
    f.init_strip(10, 1, 0, static_cast<int>(Y), 1.0, D);
    std::vector<NutrientField::Stencil> st;
    std::vector<double> rate;
    colony_lattice(f, 4, 2e4, st, rate);
    const NutrientField::SteadySolve r = f.solve_steady(st, rate, 0.1, v, 1e-10);
    ASSERT_TRUE(r.converged) << "v = " << v << ": " << r.newton_iterations << " Newton, " << r.linear_iterations << " linear, last " << r.last_update;
    // The absorber's edge, from where the profile just above it extrapolates to zero.
    auto at = [&](int row) { return f.values()[static_cast<std::size_t>(row) * f.nx()]; };
    for (int row : {10, 20, 30}) {
      const double y = row + 0.5, ya = 4.0;
      const double expect = v == 0 ? (y - ya) / (Y - ya) : (1 - std::exp(-v * (y - ya) / D)) / (1 - std::exp(-v * (Y - ya) / D));
      EXPECT_NEAR(at(row), expect, 0.03) << "v = " << v << ", row " << row;
    }
  }
}

TEST(NutrientField, SteadySolveWithoutCellsIsC0AndQuasiStaticUptakeIsTallied) {
  NutrientField f;
  f.init_strip(12, 1, 0, 15, 2.0, 50);
  auto& c = const_cast<std::vector<double>&>(f.values());
  for (double& v : c) v = 0.3;
  const NutrientField::SteadySolve r = f.solve_steady({}, {}, 0.1, 80.0, 1e-10);
  ASSERT_TRUE(r.converged);
  for (double v : f.values()) EXPECT_NEAR(v, 2.0, 1e-9);
  // A quasi-static field grants every demand and keeps its values: the boundary supplies it.
  std::vector<NutrientField::Stencil> st = {f.stencil(3, 3), f.stencil(7, 9)};
  std::vector<double> granted;
  const double before = f.total(), consumed = f.consumed();
  f.take_uptake(st, {0.5, 1.5}, granted);
  EXPECT_EQ(granted, (std::vector<double>{0.5, 1.5}));
  EXPECT_EQ(f.total(), before);
  EXPECT_NEAR(f.consumed() - consumed, 2.0, 1e-9);
}

TEST(NutrientField, StencilWeightsSumToOneAndMatchSample) {
  NutrientField f;
  f.init_box(-5, -5, 10, 10, 1.0, 1.0, 1);
  auto& c = const_cast<std::vector<double>&>(f.values());
  for (std::size_t k = 0; k < c.size(); ++k) c[k] = 0.01 * static_cast<double>(k % 17);
  for (double x : {-4.9, -0.3, 0.0, 2.71, 4.4}) {
    const auto s = f.stencil(x, 0.37 * x + 0.1);
    double w = 0;
    for (double v : s.w) w += v;
    EXPECT_NEAR(w, 1.0, 1e-14);
    EXPECT_GE(f.sample(s), 0.0);
  }
  // A point exactly on a cell centre samples that cell.
  const auto s = f.stencil(-5 + 3.5, -5 + 6.5);
  EXPECT_NEAR(f.sample(s), c[6 * 10 + 3], 1e-14);
}

}  // namespace
}  // namespace colony
