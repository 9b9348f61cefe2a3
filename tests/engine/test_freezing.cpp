// The frozen interior is skipped by the loops that concern moving and growing cells: the
// mobile list must track the frozen flags, a frozen cell pushed hard enough must still wake,
// and the radial front, measured from the outer cells only, must be the front of all cells.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "engine/agents2d/simulation.hpp"
#include "engine/scenes/front_outline.hpp"
#include "engine/scenes/scene.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using nlohmann::json;
using test::config_for;

std::vector<std::uint32_t> unfrozen(const Cells& c) {
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (!c.frozen[i]) out.push_back(static_cast<std::uint32_t>(i));
  return out;
}

TEST(MobileCells, ListFollowsTheFrozenFlagsThroughARun) {
  // A shallow freeze depth, so that most cells are frozen and the sparse loops run.
  for (const char* integrator : {"explicit_euler", "rkc2", "rkc1"}) {
    json numerics = {{"freeze_depth", 10}};
    if (std::string(integrator) != "explicit_euler") numerics["integrator"] = integrator;
    Simulation sim(config_for("strip2d", {{"numerics", numerics}, {"stop", {{"time", 0.6}}}, {"params", {{"width", 20}}}}));
    if (std::string(integrator) == "explicit_euler") {  // the explicit steps from 0.45 h only
      ASSERT_TRUE(sim.advance_to(0.45)) << sim.message();
      json e = numerics;
      e["integrator"] = integrator;
      sim.set_numerics(config_for("strip2d", {{"numerics", e}, {"params", {{"width", 20}}}}).numerics);
    }
    bool sparse = false;
    while (sim.time() < 0.6 * (1 - 1e-12)) {
      ASSERT_TRUE(sim.step()) << sim.message();
      if (sim.steps() % 25 != 0) continue;
      const Cells& c = sim.cells();
      ASSERT_EQ(sim.mobile_cells(), unfrozen(c)) << integrator << " step " << sim.steps();
      sparse = sparse || 2 * sim.mobile_cells().size() <= c.size();
      // Every frozen cell with a listed pair (the only way to be pushed) is checked for waking.
      std::vector<std::uint8_t> watched(c.size(), 0);
      for (std::uint32_t i : sim.wake_candidates()) watched[i] = 1;
      const NeighbourList& nl = sim.neighbour_list();
      for (std::size_t p = 0; p < nl.pairs(); ++p)
        for (std::uint32_t i : {nl.first()[p], nl.second()[p]})
          ASSERT_TRUE(!c.frozen[i] || watched[i]) << integrator << " cell " << i;
    }
    EXPECT_TRUE(sparse) << integrator << ": the run never had most of its cells frozen";
  }
}

// Ten frozen rods in a row, one of them (index 4) frozen at no overlap; a mobile rod laid
// parallel on it at centre distance `gap` d (ids 0-10). Only cell 4 can wake (the others never do).
Simulation pushed_row(const char* integrator, double gap) {
  Simulation sim(config_for("strip2d", {{"numerics", {{"integrator", integrator}, {"dt", 1e-6}}}}));
  Cells& c = sim.mutable_cells();
  c = Cells{};
  const double l = 3.0, d = 1.0;
  for (int i = 0; i < 10; ++i) {
    c.add(2 + 3.2 * i, 5, 1, 0, l, rod_area(l, d), 10, i);
    c.frozen.back() = 1;
    c.frozen_overlap.back() = i == 4 ? 0.0 : 1e300;
  }
  c.add(2 + 3.2 * 4, 5 + gap * d, 1, 0, l, rod_area(l, d), 10, 10);
  sim.invalidate_neighbours();
  return sim;
}

// Cells are reordered at list builds: find one by its id.
std::uint8_t frozen_flag(const Simulation& sim, std::int64_t id) {
  const Cells& c = sim.cells();
  const auto it = std::find(c.id.begin(), c.id.end(), id);
  EXPECT_NE(it, c.id.end()) << "no cell with id " << id;
  return it == c.id.end() ? 2 : c.frozen[static_cast<std::size_t>(it - c.id.begin())];
}

// Whether cells with these ids are a listed pair.
bool listed(const Simulation& sim, std::int64_t a, std::int64_t b) {
  const Cells& c = sim.cells();
  const NeighbourList& nl = sim.neighbour_list();
  for (std::size_t p = 0; p < nl.pairs(); ++p) {
    const std::int64_t i = c.id[nl.first()[p]], j = c.id[nl.second()[p]];
    if ((i == a && j == b) || (i == b && j == a)) return true;
  }
  return false;
}

// Every list build is counted under one cause (/timing's list_builds_*), a wake's as "wake".
// explicit_euler rebuilds the list for a wake; rkc2 and rkc1 re-reference the woken cells
// instead (a refresh, which lists their pairs with frozen cells) and rebuild only when it declines.
TEST(Waking, AWakeIsCountedAsTheCauseOfTheListBuildItForces) {
  for (const char* integrator : {"explicit_euler", "rkc2", "rkc1"}) {
    const bool stiff = std::string(integrator) != "explicit_euler";
    for (const double gap : {0.8, 0.97}) {  // wakes, stays frozen
      Simulation sim = pushed_row(integrator, gap);
      const std::int64_t refreshes = sim.neighbour_list().refreshes();
      for (int k = 0; k < 3; ++k) ASSERT_TRUE(sim.step()) << sim.message();
      const BuildCauses& b = sim.build_causes();
      const bool woke = gap < 0.9;
      EXPECT_EQ(b.wake, woke && !stiff ? 1 : 0) << integrator << " " << gap;
      // Cell 4's frozen neighbours 3 and 5 (0.2 um apart end to end) were not listed with it
      // while it was frozen; woken, it needs them.
      EXPECT_EQ(listed(sim, 4, 3) && listed(sim, 4, 5), woke) << integrator << " " << gap;
      if (woke && stiff) {
        EXPECT_GT(sim.neighbour_list().refreshes(), refreshes) << integrator;
      }
      EXPECT_GE(b.bookkeeping, 1) << integrator << " " << gap;  // the first build
      EXPECT_EQ(b.bookkeeping + b.wake + b.ahead + b.declined + b.archive + b.stage, sim.profile().list_builds)
          << integrator << " " << gap;
    }
  }
}

TEST(Waking, AFrozenCellPushedPastWakeOverlapMovesAgain) {
  for (const char* integrator : {"explicit_euler", "rkc2", "rkc1"}) {
    Simulation sim = pushed_row(integrator, 0.8);  // overlap 0.2 d > wake_overlap 0.05
    ASSERT_TRUE(sim.step()) << sim.message();  // its first force pass sees the overlap
    EXPECT_EQ(frozen_flag(sim, 4), 0) << integrator;
    EXPECT_EQ(sim.profile().wakes, 1) << integrator;
    EXPECT_EQ(sim.mobile_cells(), unfrozen(sim.cells())) << integrator;
    for (int id : {0, 3, 5, 9}) EXPECT_EQ(frozen_flag(sim, id), 1) << integrator << " cell " << id;

    Simulation light = pushed_row(integrator, 0.97);  // overlap 0.03 d: stays frozen
    for (int k = 0; k < 3; ++k) ASSERT_TRUE(light.step()) << light.message();
    EXPECT_EQ(frozen_flag(light, 4), 1) << integrator;
    EXPECT_EQ(light.profile().wakes, 0) << integrator;
  }
}

// The radial front as the scene defines it without skipping the interior: every cell binned.
FrontProfile radial_front_of_all(const Cells& c, double d) {
  double rmax = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double a = 0.5 * (c.length[i] - d);
    const double x1 = c.x[i] + a * c.ux[i], y1 = c.y[i] + a * c.uy[i];
    const double x2 = c.x[i] - a * c.ux[i], y2 = c.y[i] - a * c.uy[i];
    rmax = std::max(rmax, std::sqrt(std::max(x1 * x1 + y1 * y1, x2 * x2 + y2 * y2)) + 0.5 * d);
  }
  if (c.size() == 0) rmax = 0.5 * d;
  const int nb = std::max(8, static_cast<int>(2 * std::numbers::pi * rmax / d));
  FrontOutline bins(FrontOutline::Frame::Polar, -std::numbers::pi, 2 * std::numbers::pi / nb, nb, true);
  for (std::size_t i = 0; i < c.size(); ++i) bins.add_capsule(c.x[i], c.y[i], c.ux[i], c.uy[i], c.length[i], d);
  FrontProfile f;
  for (double v : bins.heights())
    if (v != FrontOutline::kEmpty) f.height.push_back(v);
  f.finish();
  return f;
}

TEST(RadialFront, OuterCellsGiveTheFrontOfAllCells) {
  const RunConfig cfg = config_for("radial2d");
  const auto scene = make_scene(cfg);
  const double d = cfg.physics.diameter;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  Cells disc;
  for (int i = 0; i < 20000; ++i) {
    const double rr = 60 * std::sqrt(u(rng)), t = 2 * std::numbers::pi * u(rng), a = 2 * std::numbers::pi * u(rng);
    const double l = 2 + 2 * u(rng);
    disc.add(rr * std::cos(t), rr * std::sin(t), std::cos(a), std::sin(a), l, rod_area(l, d), 4, i);
  }
  // A deep fjord: no cell beyond r = 20 over a sector, so those bins lie far inside the rest
  // (the cheap pass must notice and bin every cell).
  Cells fjord;
  for (std::size_t i = 0; i < disc.size(); ++i) {
    const double t = std::atan2(disc.y[i], disc.x[i]);
    if (t > 0 && t < 0.5 && std::hypot(disc.x[i], disc.y[i]) > 20) continue;
    fjord.add(disc.x[i], disc.y[i], disc.ux[i], disc.uy[i], disc.length[i], disc.mass[i], 4, disc.id[i]);
  }
  Cells one;
  one.add(0.3, -0.2, 0.6, 0.8, 3, rod_area(3, d), 4, 0);
  const Cells none;
  for (const Cells* c : std::initializer_list<const Cells*>{&disc, &fjord, &one, &none}) {
    const FrontProfile want = radial_front_of_all(*c, d), got = scene->measure_front(*c, CellView{});
    EXPECT_EQ(got.height, want.height) << c->size() << " cells";
    EXPECT_EQ(got.mean, want.mean);
    EXPECT_EQ(got.max, want.max);
    EXPECT_EQ(got.roughness, want.roughness);
    // The same cells split between the active ones and an archive (the inner ones, as the
    // frozen interior is; and every other one, so that archived cells reach the front too):
    // the same front, exactly.
    for (int split = 0; split < 2; ++split) {
      Cells live, kept;
      double outer = 0;
      for (std::size_t i = 0; i < c->size(); ++i) {
        const double r = std::hypot(c->x[i], c->y[i]);
        const bool archived = split == 0 ? r < 15 : i % 2 == 1;
        Cells& to = archived ? kept : live;
        to.add(c->x[i], c->y[i], c->ux[i], c->uy[i], c->length[i], c->mass[i], 4, c->id[i]);
        if (archived) outer = std::max(outer, r + 0.5 * c->length[i]);
      }
      CellView v = kept.view();
      v.outer = outer;
      const FrontProfile parts = scene->measure_front(live, v);
      EXPECT_EQ(parts.height, want.height) << c->size() << " cells, split " << split;
      EXPECT_EQ(parts.mean, want.mean);
      EXPECT_EQ(parts.roughness, want.roughness);
    }
  }
  EXPECT_GT(radial_front_of_all(disc, d).height.size(), 300u);  // bins all round
}

}  // namespace
}  // namespace colony
