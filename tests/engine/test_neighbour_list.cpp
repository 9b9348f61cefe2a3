#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include "engine/cells.hpp"
#include "engine/geometry.hpp"
#include "engine/growth.hpp"
#include "engine/neighbour_list.hpp"

namespace colony {
namespace {

using PairSet = std::set<std::pair<std::uint32_t, std::uint32_t>>;

PairSet touching_brute(const Cells& c, double period, double d) {
  PairSet s;
  for (std::uint32_t i = 0; i < c.size(); ++i)
    for (std::uint32_t j = i + 1; j < c.size(); ++j) {
      double dx = c.x[i] - c.x[j];
      if (period > 0) dx -= period * std::nearbyint(dx / period);
      const auto p = closest_points_on_segments(dx, c.y[i] - c.y[j], c.ux[i], c.uy[i], 0.5 * (c.length[i] - d),
                                                c.ux[j], c.uy[j], 0.5 * (c.length[j] - d));
      if (std::hypot(p.dx, p.dy) < d) s.insert({i, j});
    }
  return s;
}

PairSet listed(const NeighbourList& nl) {
  PairSet s;
  for (std::size_t p = 0; p < nl.pairs(); ++p) {
    auto a = nl.first()[p], b = nl.second()[p];
    s.insert({std::min(a, b), std::max(a, b)});
  }
  return s;
}

Cells packing(int n, double w, double h, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> px(0, w), py(0, h), ang(0, 2 * std::numbers::pi), len(1, 4.4);
  Cells c;
  for (int i = 0; i < n; ++i) {
    const double t = ang(rng), l = len(rng);
    c.add(px(rng), py(rng), std::cos(t), std::sin(t), l, rod_area(l, 1), 4.4, i);
  }
  return c;
}

void expect_complete(const Cells& c, const NeighbourList& nl, double period) {
  const PairSet all = touching_brute(c, period, 1.0), have = listed(nl);
  for (const auto& pr : all) EXPECT_TRUE(have.count(pr)) << pr.first << "," << pr.second;
  EXPECT_EQ(have.size(), nl.pairs()) << "duplicate pairs";
}

TEST(NeighbourList, HoldsEveryTouchingPairOpenAndPeriodic) {
  for (double period : {0.0, 25.0, 11.0}) {  // 11 um: fewer than 3 bin columns
    Cells c = packing(300, period > 0 ? period : 25, 25, 3);
    NeighbourList nl;
    nl.build(c, period, 1.0, 0.3);
    expect_complete(c, nl, period);
  }
}

TEST(NeighbourList, StaysCompleteWhileDriftIsBelowHalfSkin) {
  Cells c = packing(300, 25, 25, 4);
  NeighbourList nl;
  nl.build(c, 25, 1.0, 0.4);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 0.01);
  for (int it = 0; it < 200 && !nl.needs_rebuild(nl.max_drift(c)); ++it) {
    for (std::size_t i = 0; i < c.size(); ++i) {
      c.x[i] += g(rng); c.y[i] += g(rng);
      c.length[i] += 0.002;
    }
  }
  EXPECT_LE(nl.max_drift(c), 0.2 + 0.05);
  expect_complete(c, nl, 25);
}

TEST(NeighbourList, DaughtersInheritPairs) {
  Cells c = packing(200, 20, 20, 8);
  for (std::size_t i = 0; i < c.size(); i += 3) c.length[i] = 4.5;  // ready to divide
  for (std::size_t i = 0; i < c.size(); ++i) c.mass[i] = rod_area(c.length[i], 1);
  NeighbourList nl;
  nl.build(c, 0, 1.0, 0.3);
  PhysicsParams p;
  std::int64_t next_id = 1000;
  Growth g;
  const auto div = g.divide(c, p, 1, next_id);
  ASSERT_GT(div.size(), 50u);
  // Mother bounds before the division: the list was just built, so 0.
  nl.add_daughters(div, c, std::vector<double>(div.size(), 0.0), 0.5 * 4.5 * p.division_angle_noise);
  expect_complete(c, nl, 0);
}

TEST(NeighbourList, FrozenPairsAreLeftOut) {
  Cells c = packing(200, 20, 20, 2);
  for (auto& f : c.frozen) f = 1;
  NeighbourList nl;
  nl.build(c, 0, 1.0, 0.3);
  EXPECT_EQ(nl.pairs(), 0u);
}

TEST(NeighbourList, MixedFrozenListsExactlyThePairsWithAMobileCell) {
  // A frozen cell looks only at mobile ones; the list must still hold every pair within reach
  // but those of two frozen cells, open and periodic.
  for (const double period : {0.0, 20.0}) {
    Cells c = packing(400, 20, 20, 5);
    for (std::size_t i = 0; i < c.size(); ++i) c.frozen[i] = (i % 10) < 7 ? 1 : 0;
    NeighbourList nl;
    const double skin = 0.3;
    nl.build(c, period, 1.0, skin);
    PairSet want;
    for (std::uint32_t i = 0; i < c.size(); ++i)
      for (std::uint32_t j = i + 1; j < c.size(); ++j) {
        if (c.frozen[i] && c.frozen[j]) continue;
        double dx = c.x[i] - c.x[j];
        if (period > 0) dx -= period * std::nearbyint(dx / period);
        const auto p = closest_points_on_segments(dx, c.y[i] - c.y[j], c.ux[i], c.uy[i], 0.5 * (c.length[i] - 1),
                                                  c.ux[j], c.uy[j], 0.5 * (c.length[j] - 1), kExactDistance);
        if (std::hypot(p.dx, p.dy) < 1.0 + skin - 1e-9) want.insert({i, j});
      }
    const PairSet have = listed(nl);
    EXPECT_EQ(have.size(), nl.pairs()) << "duplicate pairs";
    for (const auto& pr : want) EXPECT_TRUE(have.count(pr)) << pr.first << "," << pr.second;
    for (const auto& pr : have) EXPECT_FALSE(c.frozen[pr.first] && c.frozen[pr.second]);
    EXPECT_GT(want.size(), 100u);
  }
}

}  // namespace
}  // namespace colony
