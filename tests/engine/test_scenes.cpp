// Whole-scene tests: conservation (P10), determinism, growth law, instability detection.
#include <gtest/gtest.h>

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>

#include "api/run_spec.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/core/parallel.hpp"
#include "engine/core/run.hpp"
#include "tests/support/h5_compare.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using nlohmann::json;
using test::config_for;

// biomass(t) - biomass(0) = (phi / k) x (nutrient(0) + supplied - removed - nutrient(t)).
void expect_p10(Simulation& sim) {
  const PhysicsParams& p = sim.config().physics;
  const double made = sim.biomass_total() - sim.biomass_initial();
  const double used = sim.nutrient().consumed();
  ASSERT_GT(made, sim.biomass_initial());  // the colony at least doubled
  EXPECT_NEAR(made, p.phi / p.k * used, 1e-9 * made);
  EXPECT_NEAR(sim.nutrient_taken(), used, 1e-9 * used);
}

TEST(Strip2D, BiomassMadeEqualsYieldTimesNutrientUsed) {
  Simulation sim(config_for("strip2d", {{"stop", {{"time", 0.25}}}}));
  ASSERT_TRUE(sim.advance_to(0.25)) << sim.message();
  expect_p10(sim);
}

TEST(Strip2D, P10HoldsWithMovingWindowAndDroppedCells) {
  // A short freeze depth and nutrient window so that rows and cells leave during the run.
  Simulation sim(config_for("strip2d", {{"params", {{"E", 1e6}}},
                                        {"numerics", {{"freeze_depth", 12}, {"nutrient_ahead", 6}}}}));
  ASSERT_TRUE(sim.advance_to(0.6)) << sim.message();
  EXPECT_GT(sim.dropped_biomass(), 0);
  EXPECT_GT(sim.nutrient().removed(), 0);
  expect_p10(sim);
  // The cell order of every rebuild matched its grid, dropped cells and all, so the list never
  // had to sort its pairs for the threaded force pass (it did once the drops began, when the
  // order's grid still spanned the cells being dropped).
  EXPECT_GT(sim.neighbour_list().builds(), 10);
  EXPECT_EQ(sim.neighbour_list().sorted_builds(), 0);
}

TEST(Strip2D, QuasiStaticNutrientAgreesWithTimeSteppingWhereItHolds) {
  // beta = 10 (relaxation ratio 0.09), D = 1e4 with the c0 boundary 10 um ahead (supply ratio
  // 0.09): both nutrient models must make biomass at the same rate once the initial nutrient
  // stock, which only the time-stepped field has, is eaten.
  auto run = [](const char* model, double& rate) {
    Simulation sim(config_for("strip2d", {{"params", {{"width", 20}, {"beta", 10}, {"D", 1e4}}},
                                          {"numerics", {{"nutrient_ahead", 10}, {"nutrient_model", model}}}}));
    ASSERT_TRUE(sim.advance_to(0.4)) << sim.message();
    const double m = sim.biomass_total();
    ASSERT_TRUE(sim.advance_to(0.8)) << sim.message();
    rate = (sim.biomass_total() - m) / 0.4;
    expect_p10(sim);
  };
  double qs = 0, ts = 0;
  run("quasi_static", qs);
  run("time_stepped", ts);
  EXPECT_GT(qs, 0);
  EXPECT_NEAR(qs, ts, 0.03 * ts);
}

TEST(Radial2D, BiomassMadeEqualsYieldTimesNutrientUsed) {
  Simulation sim(config_for("radial2d", {{"params", {{"beta", 2.0}}}}));
  ASSERT_TRUE(sim.advance_to(0.5)) << sim.message();
  ASSERT_GT(sim.cells().size(), 30u);
  expect_p10(sim);
}

TEST(Radial2D, ExponentialGrowthAtPhiFc0WhileNutrientIsAbundant) {
  // beta tiny: the nutrient barely drops, so biomass grows as exp(phi f(c0) t).
  const auto cfg = config_for("radial2d", {{"params", {{"beta", 1e-4}, {"phi", 5}}}});
  Simulation sim(cfg);
  const double m0 = sim.biomass_total();
  ASSERT_TRUE(sim.advance_to(0.8)) << sim.message();
  const double rate = cfg.physics.phi * cfg.physics.monod(cfg.physics.c0);
  const double expect = m0 * std::exp(rate * 0.8);
  EXPECT_GT(sim.cells().size(), 20u);
  EXPECT_NEAR(sim.biomass_total(), expect, 0.01 * expect);
}

TEST(Strip2D, ExplicitStepPastStabilityLimitIsReportedUnstable) {
  // dt = 2e-4 h is ~30x the stability limit of a dense packing at E = 4e6 Pa, zeta = 200 Pa h.
  Simulation sim(config_for("strip2d", {{"numerics", {{"integrator", "explicit_euler"}, {"dt", 2e-4}}}}));
  EXPECT_FALSE(sim.advance_to(0.5));
  EXPECT_EQ(sim.status(), RunStatus::Unstable);
  EXPECT_TRUE(sim.message().find("max_overlap") != std::string::npos ||
              sim.message().find("non-finite") != std::string::npos) << sim.message();
  EXPECT_NE(sim.message().find("t = "), std::string::npos);
  for (std::size_t i = 0; i < sim.cells().size(); ++i) ASSERT_TRUE(std::isfinite(sim.cells().x[i]));
}

TEST(Strip2D, RunningDriftBoundCoversTheExactDrift) {
  // The step decides list rebuilds from a running bound; it must never be below the truth.
  Simulation sim(config_for("strip2d"));
  for (int k = 0; k < 3000; ++k) {
    ASSERT_TRUE(sim.step()) << sim.message();
    if (k % 50 == 0) {
      double bmax = 0;
      for (std::size_t i = 0; i < sim.cells().size(); ++i)
        if (!sim.cells().frozen[i]) bmax = std::max(bmax, sim.neighbour_list().drift_bound(sim.cells(), i));
      ASSERT_GE(bmax + 1e-12, sim.neighbour_list().max_drift(sim.cells())) << "step " << k;
    }
  }
  EXPECT_GT(sim.neighbour_list().builds(), 2);
}

TEST(Strip2D, StepsPastTheStopTimeKeepAFiniteClock) {
  // step() past stop.time (the runner stops there; a driver need not): the clock once landed on
  // the infinite horizon, time became infinite and the next growth step made every cell NaN.
  Simulation sim(config_for("strip2d", {{"stop", {{"time", 0.05}}}}));
  while (sim.time() < 0.05) ASSERT_TRUE(sim.step()) << sim.message();
  EXPECT_EQ(sim.time(), 0.05);
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(sim.step()) << sim.message();
  EXPECT_GT(sim.time(), 0.05);
  EXPECT_TRUE(std::isfinite(sim.time()));
  for (std::size_t i = 0; i < sim.cells().size(); ++i) ASSERT_TRUE(std::isfinite(sim.cells().x[i])) << i;
}

TEST(Strip2D, ExplicitStepInsideTheLimitIsStable) {
  Simulation sim(config_for("strip2d", {{"numerics", {{"integrator", "explicit_euler"}, {"dt", 2e-6}}}}));
  EXPECT_TRUE(sim.advance_to(0.1)) << sim.message();
  EXPECT_LT(sim.contact_stats().max_overlap, 0.5);
}

class Determinism : public ::testing::TestWithParam<const char*> {};

std::string run_file(const RunConfig& cfg, int threads, const std::string& name) {
  omp_set_num_threads(threads);
  const std::string path = test::temp_path(name);
  const auto model = make_model(cfg);
  ResultWriter w(path);
  const RunOutcome o = run_simulation(*model, &w, nullptr);
  EXPECT_EQ(o.status, RunStatus::Successful) << o.message;
  return path;
}

TEST_P(Determinism, SameSeedSameFileWithOneOrTwoThreads) {
  // "scene", "scene/integrator" or "strip2d/quasi_static" (the nutrient model)
  const std::string param = GetParam();
  const std::string scene = param.substr(0, param.find('/'));
  json patch = scene == "strip2d" ? json{{"stop", {{"time", 0.15}}}}
                                  : json{{"stop", {{"time", 1.0}, {"cells", 400}}}};
  if (scene.find("1d") != std::string::npos) patch = {{"stop", {{"time", 0.5}}}, {"params", {{"beta", 0.7}}}};
  if (param.find('/') != std::string::npos) {
    const std::string what = param.substr(param.find('/') + 1);
    if (what == "large") {
      // 1,500 cells: the front measurement's loops (from 1,024 cells) and the nutrient sweeps split.
      patch = {{"stop", {{"time", 3.0}, {"cells", 1500}}}};
    } else if (what == "wide") {
      // ~1,230 mobile cells per step on average (3,564 cells at the end), so that rkc1's (the default)
      // per-stage loops split across threads (kParallelMinItems = 1024).
      patch = {{"params", {{"width", 120}}}, {"stop", {{"time", 0.6}}}};
    } else if (what == "wide_ros2") {
      // ros2 integrates every cell and holds the frozen ones (the stage pose loop's mask): 1,808
      // cells at the end, the first frozen from ~0.5 h (228 at the end).
      patch = {{"params", {{"width", 60}}}, {"numerics", {{"integrator", "ros2"}}}, {"stop", {{"time", 0.6}}}};
    } else {
      patch["numerics"] = what == "quasi_static" ? json{{"nutrient_model", what}} : json{{"integrator", what}};
    }
  }
  const auto cfg = config_for(scene, patch);
  if (param == "strip2d/wide") {  // the case is only worth its time if the loops did split
    Simulation sim(cfg);
    std::size_t most = 0;
    for (double t = 0.05; t <= 0.6 + 1e-9; t += 0.05) {
      ASSERT_TRUE(sim.advance_to(t)) << sim.message();
      most = std::max(most, sim.mobile_cells().size());
    }
    EXPECT_GE(most, kParallelMinItems);
  }
  if (param == "strip2d/wide_ros2") {  // covers the mask only if the loop splits while cells are frozen
    Simulation sim(cfg);
    bool split_with_frozen = false;
    // Frozen cells by id: their pose, and their overlap when they froze (a cell that woke and
    // froze again between two samples has a new one, and may have moved).
    std::map<std::int64_t, std::array<double, 5>> held;
    std::size_t kept_still = 0, refrozen = 0;
    // Sampled every 0.025 h: at 0.05 h the count fell to 18 when the list-build schedule changed.
    for (double t = 0.025; t <= 0.6 + 1e-9; t += 0.025) {
      ASSERT_TRUE(sim.advance_to(t)) << sim.message();
      const Cells& c = sim.cells();
      const std::size_t n = c.size();
      split_with_frozen |= n >= kParallelMinItems && sim.mobile_cells().size() < n;
      // A cell frozen at two samples (and not woken between them) did not move, bit for bit.
      std::map<std::int64_t, std::array<double, 5>> now;
      for (std::size_t i = 0; i < n; ++i) {
        if (!c.frozen[i]) continue;
        now[c.id[i]] = {c.x[i], c.y[i], c.ux[i], c.uy[i], c.frozen_overlap[i]};
        const auto was = held.find(c.id[i]);
        if (was == held.end()) continue;
        if (was->second[4] != c.frozen_overlap[i]) { ++refrozen; continue; }
        EXPECT_EQ(was->second, now[c.id[i]]) << "cell " << c.id[i] << " at t = " << t;
        ++kept_still;
      }
      held.swap(now);
    }
    EXPECT_TRUE(split_with_frozen);
    EXPECT_GT(kept_still, 20u);
    EXPECT_LE(refrozen, static_cast<std::size_t>(sim.profile().wakes));
  }
  const std::string a = run_file(cfg, 2, "a.h5"), b = run_file(cfg, 2, "b.h5"), c = run_file(cfg, 1, "c.h5");
  EXPECT_EQ(test::compare_h5(a, b), "");
  EXPECT_EQ(test::compare_h5(a, c), "");
  // A different seed gives a different colony.
  auto other = cfg;
  other.seed += 1;
  const std::string d = run_file(other, 2, "d.h5");
  EXPECT_NE(test::compare_h5(a, d), "");
  for (const auto& f : {a, b, c, d}) std::filesystem::remove(f);
  omp_set_num_threads(2);
}

INSTANTIATE_TEST_SUITE_P(Scenes, Determinism, ::testing::Values("strip2d", "radial2d", "vertical2d", "agents1d"));
INSTANTIATE_TEST_SUITE_P(StiffMethods, Determinism,
                         ::testing::Values("strip2d/rkc2", "strip2d/ros2", "radial2d/rkc2", "radial2d/ros2", "strip2d/quasi_static",
                                           "strip2d/wide", "strip2d/wide_ros2", "radial2d/large"),
                         [](const auto& info) {
                           std::string s = info.param;
                           for (char& ch : s) if (ch == '/') ch = '_';
                           return s;
                         });

TEST(Run, StopsAtCellCountAndReportsProgress) {
  struct Counter : RunObserver {
    int progress = 0, metrics = 0;
    double last_fraction = 0;
    void on_progress(const Progress& p) override { ++progress; last_fraction = p.fraction; }
    void on_metrics(const Metrics&) override { ++metrics; }
  } obs;
  Simulation sim(config_for("radial2d", {{"stop", {{"cells", 64}, {"time", 10}}}}));
  const RunOutcome o = run_simulation(sim, nullptr, &obs, 0.0);
  EXPECT_EQ(o.status, RunStatus::Successful);
  EXPECT_EQ(o.message, "reached stop.cells");
  EXPECT_GE(o.cells, 64);
  EXPECT_GT(obs.metrics, 3);
  EXPECT_GT(obs.progress, 3);
  EXPECT_DOUBLE_EQ(obs.last_fraction, 1.0);
}

TEST(Run, CancellationKeepsAPartialResult) {
  struct CancelAfter : RunObserver {
    int metrics = 0;
    void on_metrics(const Metrics&) override { ++metrics; }
    bool cancel_requested() override { return metrics >= 3; }
  } obs;
  const std::string path = test::temp_path("cancel.h5");
  Simulation sim(config_for("strip2d"));
  {
    ResultWriter w(path);
    const RunOutcome o = run_simulation(sim, &w, &obs);
    EXPECT_EQ(o.status, RunStatus::Cancelled);
  }
  EXPECT_EQ(test::read_root_attr(path, "status"), "cancelled");
  EXPECT_GE(test::read_doubles(path, "/observables/front_position/value").size(), 3u);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace colony
