// vertical2d: adhesion forces, the agar nutrient, conservation (P10) and escape upwards.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine/agents2d/simulation.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/mechanics/neighbour_list.hpp"
#include "engine/nutrient/nutrient_field.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using test::config_for;

TEST(Adhesion, PullsApartRodsTogetherWithinRangeOnlyAndSumsToZero) {
  const double d = 1, range = 0.1, Fa = 500;
  for (const double gap : {0.05, 0.15}) {
    Cells c;
    c.add(0, 0, 1, 0, 3, rod_area(3, d), 4, 0);
    c.add(0, d + gap, 1, 0, 3, rod_area(3, d), 4, 1);
    NeighbourList list;
    list.build(c, 0.0, d, 0.3, 0, range);
    HertzContacts h;
    h.compute(c, list, 0.0, 4e6, d, Wall{}, Adhesion{Fa, 0, range});
    const double expect = gap < range ? Fa : 0.0;
    EXPECT_NEAR(h.fy[0], expect, 1e-9) << "gap " << gap;  // cell 0 (below) pulled up
    EXPECT_NEAR(h.fy[0] + h.fy[1], 0.0, 1e-12);
  }
}

TEST(Adhesion, SubstratePullsTheLowestPointDown) {
  Cells c;
  c.add(0, 0.5 + 0.05, 1, 0, 3, rod_area(3, 1), 4, 0);  // lying 0.05 um above the surface
  NeighbourList list;
  list.build(c, 0.0, 1, 0.3);
  HertzContacts h;
  h.compute(c, list, 0.0, 4e6, 1, Wall{true, 0.0}, Adhesion{0, 2000, 0.1});
  EXPECT_NEAR(h.fy[0], -2000, 1e-9);
  h.compute(c, list, 0.0, 4e6, 1, Wall{true, 0.0}, Adhesion{0, 2000, 0.01});
  EXPECT_EQ(h.fy[0], 0.0);
}

TEST(AgarField, CellsDrawFromTheSurfaceRowOnly) {
  NutrientField f;
  f.init_agar(-10, 20, 8, 1.0, 1.0, 100);
  const auto s = f.stencil(0.3, 7.0);  // a cell 7 um above the agar
  double w = 0;
  for (int k = 0; k < 4; ++k) {
    w += s.w[k];
    if (s.w[k] > 0) {
      EXPECT_GE(s.node[k], (f.ny() - 1) * f.nx());
    }
  }
  EXPECT_NEAR(w, 1.0, 1e-15);
  // Uptake at the surface, diffusion from the sides and bottom: the tally stays exact.
  std::vector<NutrientField::Stencil> st(1, s);
  std::vector<double> demand(1, 2.0), granted;
  double taken = 0;
  for (int k = 0; k < 200; ++k) {
    f.take_uptake(st, demand, granted);
    taken += granted[0];
    f.diffuse(0.01);
  }
  EXPECT_NEAR(f.consumed(), taken, 1e-12 * taken);
  f.extend_box(4);
  EXPECT_NEAR(f.consumed(), taken, 1e-12 * taken);
  EXPECT_DOUBLE_EQ(f.y_hi(), 0.0);
}

TEST(AgarField, UptakeHeightLeavesHigherCellsUnfed) {
  NutrientField f;
  f.init_agar(-10, 20, 8, 1.0, 1.0, 100, 1.0);
  const auto low = f.stencil(0.3, 0.5), high = f.stencil(0.3, 1.5);
  EXPECT_GT(f.sample(low), 0.99);
  EXPECT_EQ(f.sample(high), 0.0);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(high.node[k], NutrientField::kDepleted);
}

TEST(AgarField, ContactUptakeFeedsTheCellsTouchingTheAgarFromBeneathTheirLowestPoint) {
  NutrientField f;
  f.init_agar(-10, 20, 8, 1.0, 1.0, 100);
  f.set_contact_uptake(1.0, 0.1);
  // A rod of length 3 tilted up at 30 degrees: its lower end disk sits at y = 0.5 (touching),
  // centred at x = 2 - cos(30) = 1.134, its centre 0.5 um higher.
  const double c30 = std::cos(std::numbers::pi / 6), s30 = 0.5;
  const auto tilted = f.cell_stencil(2.0, 0.5 + s30, c30, s30, 3.0);
  const auto beneath = f.stencil(2.0 - c30, 0.5);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(tilted.node[k], beneath.node[k]);
    EXPECT_DOUBLE_EQ(tilted.w[k], beneath.w[k]);
  }
  EXPECT_GT(f.sample(tilted), 0.99);
  // The same rod with its axis reversed: the same lowest end.
  const auto reversed = f.cell_stencil(2.0, 0.5 + s30, -c30, -s30, 3.0);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(reversed.node[k], beneath.node[k]);
  // Flat, 0.05 um above the agar (within adhesion_range): fed; 0.2 um above it: not.
  EXPECT_GT(f.sample(f.cell_stencil(0.0, 0.55, 1, 0, 3.0)), 0.99);
  const auto lifted = f.cell_stencil(0.0, 0.7, 1, 0, 3.0);
  EXPECT_EQ(f.sample(lifted), 0.0);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(lifted.node[k], NutrientField::kDepleted);
}

TEST(Vertical2D, OnlyCellsTouchingTheAgarFeelItsFriction) {
  // Two identical overlapping pairs side by side, one resting on the agar, one lifted 3 um: the
  // lifted pair feels free_drag x zeta and separates 1 / free_drag times faster (explicit Euler,
  // no adhesion, so the only forces are the pairs' own repulsion).
  for (double drag : {0.1, 0.5, 1.0}) {
    Simulation sim(config_for("vertical2d", {{"params", {{"free_drag", drag}, {"cell_adhesion", 0}, {"substrate_adhesion", 0}}},
                                             {"numerics", {{"integrator", "explicit_euler"}, {"dt", 1e-6}}}}));
    Cells& c = sim.mutable_cells();
    c = Cells{};
    const double l = 2.0, d = 1.0;
    c.add(-1.4, 0.5, 1, 0, l, rod_area(l, d), 10, 0);  // on the agar: centre at d/2
    c.add(0.4, 0.5, 1, 0, l, rod_area(l, d), 10, 1);    // overlaps cell 0 by 0.2 um
    c.add(20.0, 3.5, 1, 0, l, rod_area(l, d), 10, 2);   // lifted 3 um
    c.add(21.8, 3.5, 1, 0, l, rod_area(l, d), 10, 3);
    sim.invalidate_neighbours();
    ASSERT_TRUE(sim.step()) << sim.message();
    auto x_of = [&](std::int64_t id) {
      const Cells& k = sim.cells();
      return k.x[static_cast<std::size_t>(std::find(k.id.begin(), k.id.end(), id) - k.id.begin())];
    };
    const double on = x_of(1) - x_of(0) - 1.8, off = x_of(3) - x_of(2) - 1.8;
    ASSERT_GT(on, 0.0);
    EXPECT_NEAR(off / on, 1.0 / drag, 1e-9 / drag) << "free_drag " << drag;
  }
}

TEST(Vertical2D, BiomassMadeEqualsYieldTimesNutrientUsedAndCellsLeaveTheSubstrate) {
  Simulation sim(config_for("vertical2d", {{"stop", {{"time", 1.6}}}}));
  ASSERT_TRUE(sim.advance_to(1.6)) << sim.message();
  const PhysicsParams& p = sim.config().physics;
  const double made = sim.biomass_total() - sim.biomass_initial();
  const double used = sim.nutrient().consumed();
  ASSERT_GT(made, 100 * sim.biomass_initial());
  EXPECT_NEAR(made, p.phi / p.k * used, 1e-9 * made);
  double top = 0;
  for (double y : sim.cells().y) top = std::max(top, y);
  EXPECT_GT(top, 3.0);  // a second and third layer: cells escaped into z
  for (double y : sim.cells().y) EXPECT_GT(y, 0.0);  // nobody sinks into the agar
  // The cell order matched each build's grid (whose bin includes the adhesion range).
  EXPECT_GT(sim.neighbour_list().builds(), 10);
  EXPECT_EQ(sim.neighbour_list().sorted_builds(), 0);
}

}  // namespace
}  // namespace colony
