#include <gtest/gtest.h>

#include <cmath>

#include "engine/agents2d/growth.hpp"
#include "engine/nutrient/nutrient_field.hpp"

namespace colony {
namespace {

TEST(Division, ConservesBiomassAndKeepsTips) {
  PhysicsParams p;
  p.division_angle_noise = 0;
  Cells c;
  const double l = 4.2, th = 0.7;
  c.add(1.0, 2.0, std::cos(th), std::sin(th), l, rod_area(l, 1), 4.1, 0);
  std::int64_t next = 1;
  Growth g;
  const auto div = g.divide(c, p, 5, next);
  ASSERT_EQ(div.size(), 1u);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_NEAR(c.mass[0] + c.mass[1], rod_area(l, 1), 1e-12);
  EXPECT_DOUBLE_EQ(c.mass[0], c.mass[1]);
  // Outer tips where the mother's were.
  const double a0 = 0.5 * c.length[0], a1 = 0.5 * c.length[1];
  EXPECT_NEAR(c.x[0] - a0 * c.ux[0], 1.0 - 0.5 * l * std::cos(th), 1e-12);
  EXPECT_NEAR(c.y[1] + a1 * c.uy[1], 2.0 + 0.5 * l * std::sin(th), 1e-12);
  EXPECT_NE(c.id[0], c.id[1]);
  EXPECT_NE(c.id[0], 0);
  // Division lengths are drawn per daughter id, inside l_max (1 +- sigma).
  for (int k = 0; k < 2; ++k) {
    EXPECT_GE(c.div_length[k], p.l_max() * (1 - p.division_noise));
    EXPECT_LE(c.div_length[k], p.l_max() * (1 + p.division_noise));
  }
}

TEST(Division, AngleNoiseIsBoundedAndSeeded) {
  PhysicsParams p;
  p.division_angle_noise = 0.01;
  for (std::uint64_t seed : {1u, 2u}) {
    Cells c;
    c.add(0, 0, 1, 0, 4.5, rod_area(4.5, 1), 4, 0);
    std::int64_t next = 1;
    Growth g;
    g.divide(c, p, seed, next);
    for (int k = 0; k < 2; ++k) EXPECT_LE(std::fabs(std::atan2(c.uy[k], c.ux[k])), 0.01 + 1e-15);
  }
  EXPECT_NE(division_length(p, 1, 10), division_length(p, 2, 10));
  EXPECT_EQ(division_length(p, 1, 10), division_length(p, 1, 10));
}

// Five 2 um rods in a row on a 10 x 10 um strip of c = 1.
struct RowOfCells {
  NutrientField f;
  Cells c;
  RowOfCells() {
    f.init_strip(10, 1, 0, 10, 1.0, 100);
    for (int i = 0; i < 5; ++i) c.add(1 + 2 * i, 3, 1, 0, 2, rod_area(2, 1), 4, i);
  }
};

TEST(Growth, BiomassMadeIsYieldTimesNutrientTaken) {
  PhysicsParams p;
  p.k = 3; p.phi = 10;
  RowOfCells r;
  NutrientField& f = r.f;
  Growth g;
  const double before = f.total();
  const GrowthStep s = g.grow(r.c, f, p, 1e-3);
  EXPECT_GT(s.biomass_made, 0);
  EXPECT_NEAR(s.biomass_made, p.phi / p.k * s.nutrient_taken, 1e-14 * s.biomass_made);
  EXPECT_NEAR(before - f.total() + f.supplied(), s.nutrient_taken, 1e-13 * before);
}

TEST(Growth, StarvedGridNeverGoesNegative) {
  PhysicsParams p;
  p.k = 1e5; p.phi = 10;  // absurd uptake: one step would eat far more than is there
  RowOfCells r;
  NutrientField& f = r.f;
  Growth g;
  const double before = f.total();
  const GrowthStep s = g.grow(r.c, f, p, 1.0);
  for (double v : f.values()) EXPECT_GE(v, 0.0);
  EXPECT_NEAR(before - f.total(), s.nutrient_taken, 1e-12 * before);
  EXPECT_NEAR(s.biomass_made, p.phi / p.k * s.nutrient_taken, 1e-12 * s.biomass_made);
}

TEST(Growth, MobileListGivesTheSameGrowthAsCheckingEveryCell) {
  // The list the simulation keeps (frozen cells left out) must change nothing, to the bit.
  PhysicsParams p;
  p.k = 3; p.phi = 10;
  RowOfCells a, b;
  for (RowOfCells* r : {&a, &b}) { r->c.frozen[1] = 1; r->c.frozen[3] = 1; r->c.length[4] = 3.99; r->c.mass[4] = rod_area(3.99, 1); }
  std::vector<std::uint32_t> mobile = {0, 2, 4};
  Growth ga, gb;
  const GrowthStep sa = ga.grow(a.c, a.f, p, 2e-3);
  const GrowthStep sb = gb.grow(b.c, b.f, p, 2e-3, &mobile);
  EXPECT_EQ(sa.biomass_made, sb.biomass_made);
  EXPECT_EQ(sa.nutrient_taken, sb.nutrient_taken);
  EXPECT_EQ(sa.growth_rate_sum, sb.growth_rate_sum);
  EXPECT_EQ(a.c.mass, b.c.mass);
  EXPECT_EQ(a.f.values(), b.f.values());
  EXPECT_EQ(a.c.mass[1], rod_area(2, 1));  // frozen: not grown
  std::int64_t na = 10, nb = 10;
  const auto da = ga.divide(a.c, p, 1, na);
  const auto db = gb.divide(b.c, p, 1, nb, &mobile);
  ASSERT_EQ(da.size(), 1u);  // cell 4 passed its division length
  EXPECT_EQ(da, db);
  EXPECT_EQ(a.c.x, b.c.x);
  EXPECT_EQ(mobile, (std::vector<std::uint32_t>{0, 2, 4, 5}));  // the daughter appended
}

}  // namespace
}  // namespace colony
