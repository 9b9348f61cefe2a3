// vertical2d: adhesion forces, the agar nutrient, conservation (P10) and escape upwards.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "engine/cells.hpp"
#include "engine/contact_forces.hpp"
#include "engine/neighbour_list.hpp"
#include "engine/nutrient_field.hpp"
#include "engine/simulation.hpp"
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
