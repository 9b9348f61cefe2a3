// The 1D rungs of the ladder: the nutrient solver against a known solution, the two continuum
// models (conservation, the paper's predictions, convergence at the order claimed) and the 1D
// agents (conservation, implicit against explicit, the bulk density rho0 / beta).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <vector>

#include "engine/core/model.hpp"
#include "engine/core/run.hpp"
#include "engine/nutrient/field1d.hpp"
#include "engine/oned/continuum1d.hpp"
#include "tests/support/h5_compare.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using nlohmann::json;
using test::config_for;

// Steps a model to time t (the last step may overshoot by less than dt).
void advance(Model& m, double t) {
  while (m.time() < t * (1 - 1e-12)) ASSERT_TRUE(m.step()) << m.message();
}

double front_at(const RunConfig& cfg, double t) {
  auto m = make_model(cfg);
  advance(*m, t);
  return m->measure().front_position;
}

// P10 through the model's own measurements: biomass made = (phi / k) x nutrient consumed.
void expect_balance(const RunConfig& cfg, double t, double tol) {
  auto m = make_model(cfg);
  const Metrics m0 = m->measure();
  advance(*m, t);
  const Metrics m1 = m->measure();
  const double made = m1.biomass - m0.biomass;
  ASSERT_GT(made, m0.biomass);  // the colony at least doubled
  EXPECT_NEAR(made, cfg.physics.phi / cfg.physics.k * m1.nutrient_consumed, tol * made);
}

// Steady state with a uniform sink a: c = c0 cosh(x / lambda) / cosh(X / lambda), lambda =
// sqrt(D / a), X the reservoir node's position. Returns the largest node error.
double steady_error(int n) {
  const double L = 20, D = 4, a = 1, c0 = 1;
  Field1D f;
  f.init(n, L / n, c0, D);
  std::vector<double> sink(n, a), taken;
  for (int k = 0; k < 400; ++k) f.step(1.0, sink, taken);
  const double lam = std::sqrt(D / a), X = L + 0.5 * L / n;
  double err = 0;
  for (int i = 0; i < n; ++i)
    err = std::max(err, std::fabs(f.values()[i] - c0 * std::cosh(f.x(i) / lam) / std::cosh(X / lam)));
  return err;
}

TEST(Field1D, ConvergesToTheSteadySolutionAtSecondOrderInH) {
  const double e1 = steady_error(40), e2 = steady_error(80), e3 = steady_error(160);
  EXPECT_LT(e3, 1e-3);
  EXPECT_NEAR(std::log2(e1 / e2), 2.0, 0.25);
  EXPECT_NEAR(std::log2(e2 / e3), 2.0, 0.25);
}

TEST(Field1D, WhatTheGridLosesIsTheUptakeItReports) {
  Field1D f;
  f.init(50, 0.5, 1.0, 10);
  std::vector<double> sink(50, 0.0), taken;
  for (int i = 0; i < 20; ++i) sink[i] = 3.0;
  double uptake = 0;
  for (int k = 0; k < 300; ++k) {
    f.step(0.01, sink, taken);
    for (double u : taken) uptake += u;
  }
  EXPECT_GT(f.supplied(), 0);
  EXPECT_NEAR(f.consumed(), uptake, 1e-12 * uptake);
  for (double c : f.values()) EXPECT_GE(c, 0);
}

// ---- continuum1d-incompressible -------------------------------------------------------------

RunConfig incompressible(double beta, json extra = json::object()) {
  json p = {{"params", {{"beta", beta}}}, {"numerics", {{"domain_length", 1500}}}};
  p.merge_patch(extra);
  return config_for("continuum1d-incompressible", p);
}

TEST(ContinuumIncompressible, BiomassMadeEqualsYieldTimesNutrientUsed) {
  // Rounding grows with the number of steps: 1.2e-12 over 0.5 h at the default 0.0002 / phi
  // (2,500 steps; 1e-12 held at the old 0.001 / phi).
  expect_balance(incompressible(0.7), 0.5, 1e-11);
  expect_balance(incompressible(1.6), 1.0, 1e-11);
}

// P1: dx0/dt is constant only at beta = 1; it grows below and decays above.
double late_over_early_speed(double beta, double t1, double t2) {
  auto m = make_model(incompressible(beta));
  auto speed_at = [&](double t) {
    advance(*m, t);
    const double x = m->measure().front_position, t0 = m->time();
    EXPECT_TRUE(m->step());
    return (m->measure().front_position - x) / (m->time() - t0);
  };
  const double a = speed_at(t1);
  return speed_at(t2) / a;
}

TEST(ContinuumIncompressible, ConstantSpeedOnlyAtBetaOne) {
  EXPECT_NEAR(late_over_early_speed(1.0, 2.0, 4.0), 1.0, 0.05);
  EXPECT_GT(late_over_early_speed(0.7, 0.3, 0.6), 1.5);
  EXPECT_LT(late_over_early_speed(1.5, 1.0, 4.0), 0.7);
}

TEST(ContinuumIncompressible, FrontConvergesAtFirstOrderInDt) {
  const double dt = 4e-3;
  const double a = front_at(incompressible(0.7, {{"numerics", {{"dt", dt}}}}), 0.4);
  const double b = front_at(incompressible(0.7, {{"numerics", {{"dt", dt / 2}}}}), 0.4);
  const double c = front_at(incompressible(0.7, {{"numerics", {{"dt", dt / 4}}}}), 0.4);
  EXPECT_NEAR(std::log2((a - b) / (b - c)), 1.0, 0.2);
}

TEST(ContinuumIncompressible, StopsCleanlyAtTheDomainBound) {
  RunConfig cfg = incompressible(0.3, {{"numerics", {{"domain_length", 300}}}});
  cfg.stop.time = 100;
  auto m = make_model(cfg);
  const RunOutcome o = run_simulation(*m, nullptr, nullptr);
  EXPECT_EQ(o.status, RunStatus::Successful);
  EXPECT_NE(o.message.find("domain bound"), std::string::npos) << o.message;
  EXPECT_LT(o.time, 100);
}

// ---- continuum1d-compressible ---------------------------------------------------------------

RunConfig compressible(double beta, json extra = json::object()) {
  json p = {{"params", {{"beta", beta}}}, {"numerics", {{"domain_length", 1500}}}};
  p.merge_patch(extra);
  return config_for("continuum1d-compressible", p);
}

TEST(ContinuumCompressible, PressureLawIsHertzian) {
  EXPECT_EQ(hertz_pressure(0.9, 1.0, 4e6), 0.0);
  EXPECT_NEAR(hertz_pressure(2.0, 1.0, 4e6), 4e6 * std::pow(0.5, 1.5), 1e-6);
  const double r = 1.3, e = 1e-6;
  EXPECT_NEAR(hertz_pressure_slope(r, 1.0, 4e6),
              (hertz_pressure(r + e, 1.0, 4e6) - hertz_pressure(r - e, 1.0, 4e6)) / (2 * e), 1e-3);
}

TEST(ContinuumCompressible, BiomassMadeEqualsYieldTimesNutrientUsed) {
  expect_balance(compressible(0.6), 1.0, 1e-12);
}

// P2: a travelling wave for beta < 1 with rho(-inf) = rho0 / beta.
TEST(ContinuumCompressible, TravellingWaveWithBulkDensityRho0OverBeta) {
  for (double beta : {0.5, 0.8}) {
    auto m = make_model(compressible(beta, {{"output", {{"metrics_interval", 0.05}}}}));
    double v1 = 0, v2 = 0;
    for (double t = 0.05; t <= 3.0 + 1e-9; t += 0.05) {
      advance(*m, t);
      const Metrics s = m->measure();
      if (std::fabs(t - 2.0) < 1e-6) v1 = s.speed;
      if (std::fabs(t - 3.0) < 1e-6) v2 = s.speed;
    }
    EXPECT_GT(v1, 10);
    EXPECT_NEAR(v2 / v1, 1.0, 0.03) << "beta " << beta;
    EXPECT_NEAR(m->measure().packing_fraction, 1 / beta, 0.02 / beta) << "beta " << beta;
  }
}

TEST(ContinuumCompressible, FrontConvergesAtFirstOrderInDt) {
  const double dt = 2e-3;
  const double a = front_at(compressible(0.6, {{"numerics", {{"dt", dt}}}}), 0.6);
  const double b = front_at(compressible(0.6, {{"numerics", {{"dt", dt / 2}}}}), 0.6);
  const double c = front_at(compressible(0.6, {{"numerics", {{"dt", dt / 4}}}}), 0.6);
  EXPECT_NEAR(std::log2((a - b) / (b - c)), 1.0, 0.3);
}

TEST(ContinuumCompressible, StableAndNonNegativeForLargeG) {
  // G = E / (mu D rho0) = 2e5 at a step ~1e4 x the explicit diffusion limit h^2 mu / (2 p').
  RunConfig cfg = compressible(0.5, {{"params", {{"E", 4e8}}}, {"numerics", {{"dt", 5e-3}}}});
  cfg.stop.time = 0.3;
  const std::string path = test::temp_path("stiff.h5");
  auto m = make_model(cfg);
  {
    ResultWriter w(path);
    ASSERT_EQ(run_simulation(*m, &w, nullptr).status, RunStatus::Successful) << m->message();
  }
  // The large step is stable and, to first order, right: against a step 50 x smaller.
  const double ref = front_at(compressible(0.5, {{"params", {{"E", 4e8}}}, {"numerics", {{"dt", 1e-4}}}}), 0.3);
  EXPECT_NEAR(m->measure().front_position, ref, 0.1 * ref);
  const auto rho = test::read_doubles(path, "/fields/rho/value");  // every snapshot
  ASSERT_FALSE(rho.empty());
  for (double r : rho) ASSERT_GE(r, -1e-12);
  std::filesystem::remove(path);
}

// ---- agents1d -------------------------------------------------------------------------------

RunConfig agents(double beta, json extra = json::object()) {
  json p = {{"params", {{"beta", beta}}}, {"numerics", {{"domain_length", 1500}}}};
  p.merge_patch(extra);
  return config_for("agents1d", p);
}

TEST(Agents1D, BiomassMadeEqualsYieldTimesNutrientUsed) {
  expect_balance(agents(0.6), 0.8, 1e-12);
  // 1.6e5 explicit steps on 1500 nodes: the field's rounding alone may add up to
  // steps x nodes x eps x c0 h ~ 5e-8, i.e. ~3e-9 of the biomass made.
  expect_balance(agents(0.6, {{"numerics", {{"integrator", "explicit_euler"}}}}), 0.08, 2e-8);
}

TEST(Agents1D, ImplicitAgreesWithExplicitAtTheReferenceStep) {
  const double ref = front_at(agents(0.6, {{"numerics", {{"integrator", "explicit_euler"}}}}), 0.3);
  const double imp = front_at(agents(0.6, {{"numerics", {{"dt", 1e-5}}}}), 0.3);
  EXPECT_NEAR(imp, ref, 0.005 * ref);
}

TEST(Agents1D, ImplicitFrontConvergesAtFirstOrderInDt) {
  // Without division noise the colony's history is smooth in dt (no division reordered).
  const json nd = {{"params", {{"division_noise", 0.0}}}};
  auto at = [&](double dt) {
    json p = nd;
    p["numerics"] = {{"dt", dt}};
    return front_at(agents(0.6, p), 0.4);
  };
  const double a = at(4e-4), b = at(2e-4), c = at(1e-4);
  EXPECT_NEAR(std::log2((a - b) / (b - c)), 1.0, 0.3) << a << " " << b << " " << c;
}

TEST(Agents1D, ExplicitPastItsStabilityLimitIsReportedUnstable) {
  auto m = make_model(agents(0.6, {{"numerics", {{"integrator", "explicit_euler"}, {"dt", 1e-4}}}}));
  bool ok = true;
  while (ok && m->time() < 0.5) ok = m->step();
  EXPECT_FALSE(ok);
  EXPECT_EQ(m->status(), RunStatus::Unstable) << m->message();
}

TEST(Agents1D, BulkIsSqueezedToRho0OverBetaAndTheFrontMovesSteadily) {
  auto m = make_model(agents(0.7, {{"numerics", {{"domain_length", 3000}}}, {"output", {{"metrics_interval", 0.05}}}}));
  double v1 = 0, v2 = 0;
  for (double t = 0.05; t <= 4.0 + 1e-9; t += 0.05) {
    advance(*m, t);
    const Metrics s = m->measure();
    if (std::fabs(t - 3.0) < 1e-6) v1 = s.speed;
    if (std::fabs(t - 4.0) < 1e-6) v2 = s.speed;
  }
  const Metrics s = m->measure();
  EXPECT_NEAR(v2 / v1, 1.0, 0.05);
  EXPECT_NEAR(s.packing_fraction, 1 / 0.7, 0.03);
}

TEST(Agents1D, FreezingTheStarvedBulkChangesTheFrontByAFewPercentAtMost) {
  auto on = make_model(agents(0.7, {{"numerics", {{"freeze", true}}}}));
  advance(*on, 2.0);
  const Metrics s = on->measure();
  EXPECT_GT(s.frozen_cells, s.cells / 2);  // most of the starved bulk is not integrated
  const double off = front_at(agents(0.7), 2.0);
  EXPECT_NEAR(s.front_position, off, 0.03 * off);
}

}  // namespace
}  // namespace colony
