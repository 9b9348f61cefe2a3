#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <set>

#include "engine/agents2d/growth.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/geometry.hpp"
#include "engine/mechanics/neighbour_list.hpp"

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

// A cell's end points at a build (x0, y0, x1, y1 per cell).
struct Ends {
  std::vector<double> x0, y0, x1, y1;
  void take(const Cells& c, double d) {
    const std::size_t n = c.size();
    x0.resize(n); y0.resize(n); x1.resize(n); y1.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const double a = 0.5 * (c.length[k] - d);
      x0[k] = c.x[k] - a * c.ux[k]; y0[k] = c.y[k] - a * c.uy[k];
      x1[k] = c.x[k] + a * c.ux[k]; y1[k] = c.y[k] + a * c.uy[k];
    }
  }
  // How far cell k's end points now lie from its segment then (um, no periodic image).
  double from(const Cells& c, std::size_t k, double d) const {
    const double a = 0.5 * (c.length[k] - d);
    auto dist = [&](double px, double py) {
      const double ex = x1[k] - x0[k], ey = y1[k] - y0[k], l2 = ex * ex + ey * ey;
      const double t = l2 > 0 ? std::clamp(((px - x0[k]) * ex + (py - y0[k]) * ey) / l2, 0.0, 1.0) : 0.0;
      return std::hypot(x0[k] + t * ex - px, y0[k] + t * ey - py);
    };
    return std::max(dist(c.x[k] - a * c.ux[k], c.y[k] - a * c.uy[k]), dist(c.x[k] + a * c.ux[k], c.y[k] + a * c.uy[k]));
  }
};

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

TEST(NeighbourList, FrozenBlockListsExactlyThePairsWithAMobileCell) {
  // A solid frozen block: the build skips bins of frozen cells with no mobile cell in reach, and
  // must still list every pair within reach but those of two frozen cells, and nothing farther.
  for (const double period : {0.0, 40.0}) {
    Cells c = packing(1600, 40, 40, 7);
    for (std::size_t i = 0; i < c.size(); ++i) c.frozen[i] = c.x[i] < 25 ? 1 : 0;
    NeighbourList nl;
    const double skin = 0.3, reach = 1.0 + skin;
    nl.build(c, period, 1.0, skin);
    PairSet want;
    auto dist = [&](std::uint32_t i, std::uint32_t j) {
      double dx = c.x[i] - c.x[j];
      if (period > 0) dx -= period * std::nearbyint(dx / period);
      const auto p = closest_points_on_segments(dx, c.y[i] - c.y[j], c.ux[i], c.uy[i], 0.5 * (c.length[i] - 1),
                                                c.ux[j], c.uy[j], 0.5 * (c.length[j] - 1), kExactDistance);
      return std::hypot(p.dx, p.dy);
    };
    for (std::uint32_t i = 0; i < c.size(); ++i)
      for (std::uint32_t j = i + 1; j < c.size(); ++j)
        if (!(c.frozen[i] && c.frozen[j]) && dist(i, j) < reach - 1e-9) want.insert({i, j});
    const PairSet have = listed(nl);
    EXPECT_EQ(have.size(), nl.pairs()) << "duplicate pairs";
    for (const auto& pr : want) EXPECT_TRUE(have.count(pr)) << pr.first << "," << pr.second << " period " << period;
    for (const auto& pr : have) {
      EXPECT_FALSE(c.frozen[pr.first] && c.frozen[pr.second]);
      EXPECT_LT(dist(pr.first, pr.second), reach + 1e-9);
    }
    std::size_t frozen_mobile = 0;
    for (const auto& pr : want) frozen_mobile += c.frozen[pr.first] != c.frozen[pr.second];
    EXPECT_GT(frozen_mobile, 30u);  // the block's face is in the list
  }
}

TEST(NeighbourList, RefreshKeepsTheListCompleteWhileCellsMoveManySkins) {
  // A quarter of the cells travel several skins (and some turn) while the rest jitter, a block
  // of cells is frozen, and a third of the cells divide half way. Whenever a cell has drifted
  // past half of its allowance, refresh re-references the cells that did, as Simulation does.
  // At every step the list must hold every pair (with a mobile cell) closer than
  // d + skin - 2 x (largest drift): what the references guarantee, and more than touching.
  for (const double period : {0.0, 25.0, 11.0}) {  // 11 um: fewer than 3 bin columns
    Cells c = packing(300, period > 0 ? period : 25, 25, 11);
    for (std::size_t i = 0; i < c.size(); ++i) c.frozen[i] = c.y[i] < 6 ? 1 : 0;
    const double d = 1.0, skin = 0.4, half = 0.5 * skin;
    NeighbourList nl;
    nl.build(c, period, d, skin, 4.4 + skin);
    Ends at_build;  // to check reference_drift, which the frozen archive's slack relies on
    at_build.take(c, d);
    double ref_drift_max = 0;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> ang(0, 2 * std::numbers::pi);
    std::normal_distribution<double> jitter(0, 0.002);
    std::vector<double> vx, vy, w;
    auto velocities = [&] {
      for (std::size_t i = vx.size(); i < c.size(); ++i) {
        const double t = ang(rng), fast = i % 4 == 0 ? 0.015 : 0.0;
        vx.push_back(fast * std::cos(t)); vy.push_back(fast * std::sin(t));
        w.push_back(i % 8 == 0 ? 0.004 : 0.0);
      }
    };
    velocities();
    std::size_t checked = 0;
    for (int it = 0; it < 500; ++it) {
      for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.frozen[i]) continue;
        c.x[i] += vx[i] + jitter(rng); c.y[i] += vy[i] + jitter(rng);
        const double cs = std::cos(w[i]), sn = std::sin(w[i]), ux = c.ux[i], uy = c.uy[i];
        c.ux[i] = cs * ux - sn * uy; c.uy[i] = sn * ux + cs * uy;
      }
      if (it == 250) {  // a third of the mobile cells divide; their daughters move too
        std::vector<double> bounds;
        for (std::size_t i = 0; i < c.size(); ++i)
          if (!c.frozen[i] && i % 3 == 0) {
            c.length[i] = c.div_length[i];
            c.mass[i] = rod_area(c.length[i], d);
            bounds.push_back(nl.drift_bound(c, i));
          }
        PhysicsParams p;
        std::int64_t next_id = 10000;
        Growth g;
        const auto div = g.divide(c, p, 1, next_id);
        ASSERT_EQ(div.size(), bounds.size());
        nl.add_daughters(div, c, bounds, 0.5 * 4.4 * p.division_angle_noise);
        for (auto* v : {&at_build.x0, &at_build.y0, &at_build.x1, &at_build.y1}) v->resize(c.size());
        for (const auto& [m, dd] : div) {  // a daughter's segment at the build: its mother's
          at_build.x0[dd] = at_build.x0[m]; at_build.y0[dd] = at_build.y0[m];
          at_build.x1[dd] = at_build.x1[m]; at_build.y1[dd] = at_build.y1[m];
        }
        velocities();
      }
      if (nl.tighten(c) > 0.5 * half) {
        double left = 0;
        // It declines once the appended pairs pass 4,096 (cells here pass through each other
        // and gain new neighbours all the time): then a build, as Simulation does.
        if (nl.refresh(c, 0.5 * half, c.size(), left)) EXPECT_LE(left, 0.5 * half);
        else { nl.build(c, period, d, skin, 4.4 + skin); at_build.take(c, d); }
      }
      const double drift = nl.max_drift(c);
      ASSERT_LT(drift, half);
      // Every mobile cell lies within reference_drift + its drift of its segment at the build
      // (periodic moves wrap nothing here: cells are not wrapped back into the period).
      for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.frozen[i]) continue;
        ref_drift_max = std::max(ref_drift_max, nl.reference_drift(i));
        ASSERT_LE(at_build.from(c, i, d), nl.reference_drift(i) + nl.drift_bound(c, i) + 1e-12)
            << "cell " << i << " step " << it << " period " << period;
      }
      if (it % 25 != 24) continue;
      const double reach = d + skin - 2 * drift - 1e-9;
      const PairSet have = listed(nl);
      EXPECT_EQ(have.size(), nl.pairs()) << "duplicate pairs";
      for (std::uint32_t i = 0; i < c.size(); ++i)
        for (std::uint32_t j = i + 1; j < c.size(); ++j) {
          if (c.frozen[i] && c.frozen[j]) continue;
          double dx = c.x[i] - c.x[j];
          if (period > 0) dx -= period * std::nearbyint(dx / period);
          const auto sp = closest_points_on_segments(dx, c.y[i] - c.y[j], c.ux[i], c.uy[i], 0.5 * (c.length[i] - d),
                                                     c.ux[j], c.uy[j], 0.5 * (c.length[j] - d), kExactDistance);
          if (std::hypot(sp.dx, sp.dy) < reach) {
            ++checked;
            EXPECT_TRUE(have.count({i, j})) << i << "," << j << " period " << period << " step " << it;
          }
        }
    }
    EXPECT_LE(nl.builds(), 3);
    EXPECT_GT(nl.refreshes(), 20 * nl.builds());
    EXPECT_GT(ref_drift_max, 4 * half);  // cells were re-referenced many times
    EXPECT_GT(checked, 2000u);
  }
}

TEST(NeighbourList, RefreshDeclinesWhenTooManyCellsMovedAndLeavesTheListAsItWas) {
  Cells c = packing(300, 25, 25, 12);
  NeighbourList nl;
  nl.build(c, 0, 1.0, 0.4, 4.8);
  for (std::size_t i = 0; i < c.size(); ++i) c.x[i] += 0.15;  // every cell past 0.1 um
  nl.tighten(c);
  const std::size_t pairs = nl.pairs();
  double left = -1;
  EXPECT_FALSE(nl.refresh(c, 0.1, 100, left));
  EXPECT_EQ(nl.declined(), NeighbourList::Decline::Batch);
  // Re-referenced, each cell's reference would lie 0.15 um from the one at the build: past a
  // reach limit of 0.14 um (Simulation's: the frozen archive's slack less half the skin).
  EXPECT_FALSE(nl.refresh(c, 0.1, 300, left, nullptr, 0.14));
  EXPECT_EQ(nl.declined(), NeighbourList::Decline::Reach);
  EXPECT_EQ(nl.pairs(), pairs);
  EXPECT_EQ(nl.refreshes(), 0);
  EXPECT_NEAR(nl.max_drift(c), 0.15, 1e-12);  // the references did not move either
  EXPECT_EQ(nl.reference_drift(3), 0.0);
  EXPECT_TRUE(nl.refresh(c, 0.1, 300, left, nullptr, 0.16));
  EXPECT_EQ(nl.declined(), NeighbourList::Decline::None);
  EXPECT_NEAR(nl.reference_drift(3), 0.15, 1e-12);
  EXPECT_EQ(left, 0.0);
  EXPECT_LT(nl.max_drift(c), 1e-12);
  expect_complete(c, nl, 0);
  // `also`: cells re-referenced whatever their drift (a retried attempt's far runners).
  c.x[5] += 0.05;
  c.x[7] += 0.04;
  nl.tighten(c);
  const std::vector<std::uint32_t> also = {5};
  EXPECT_TRUE(nl.refresh(c, 1.0, 300, left, &also));
  EXPECT_NEAR(left, 0.04, 1e-12);                    // cell 7 kept its reference
  EXPECT_NEAR(nl.max_drift(c), 0.04, 1e-12);
  EXPECT_LT(nl.drift_bound(c, 5), 1e-12);
  // Per-cell thresholds (the look-ahead: a fast cell needs more room for its next step): cell 7
  // (0.04 um) goes under its own 0.03, cell 9 (0.02 um) stays under its 0.05, and cells past
  // the list's end take the common threshold.
  c.x[9] += 0.02;
  nl.tighten(c);
  std::vector<double> own(10, 1.0);
  own[7] = 0.03;
  own[9] = 0.05;
  EXPECT_TRUE(nl.refresh(c, 1.0, 300, left, nullptr, std::numeric_limits<double>::infinity(), &own));
  EXPECT_LT(nl.drift_bound(c, 7), 1e-12);
  EXPECT_NEAR(nl.drift_bound(c, 9), 0.02, 1e-12);
  EXPECT_NEAR(left, 0.02, 1e-12);
  c.x[20] += 0.5;  // past own's end: under the common 0.1
  nl.tighten(c);
  EXPECT_TRUE(nl.refresh(c, 0.1, 300, left, nullptr, std::numeric_limits<double>::infinity(), &own));
  EXPECT_LT(nl.drift_bound(c, 20), 1e-12);
  EXPECT_NEAR(nl.drift_bound(c, 9), 0.02, 1e-12);
  expect_complete(c, nl, 0);
}

TEST(NeighbourList, TurnMoveBoundCoversTheDriftAfterAnRkc2Turn) {
  // rkc2's inner stages trust bound_from at the start pose plus turn_move_bound for the drift at
  // the stage pose (Simulation::set_pose): that sum must never be below bound_from there. Random
  // base and start poses, moves from none to several um, turns up to 3 rad, no move at all with
  // a pure turn (where a missing a |theta| term would show at once).
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  double tightest = 1e300;
  for (int n = 0; n < 200000; ++n) {
    const double a = 0.5 + 1.5 * (U(rng) + 1), ba = a + 0.2 * U(rng), base = 0.3 * (U(rng) + 1);
    const double phi0 = 3.2 * U(rng), phib = phi0 + (n % 3 == 0 ? 0.0 : 0.3 * U(rng));
    const double ux0 = std::cos(phi0), uy0 = std::sin(phi0), bux = std::cos(phib), buy = std::sin(phib);
    const double bx = 0.0, by = 0.0, x0 = n % 3 == 0 ? 0.0 : U(rng), y0 = n % 3 == 0 ? 0.0 : U(rng);
    const double scale = n % 4 == 0 ? 0.0 : std::pow(10.0, 2 * U(rng));
    const double dx = scale * U(rng), dy = scale * U(rng), th = 3.0 * U(rng);
    const double inv = 1.0 / std::sqrt(1.0 + th * th);
    const double ux = (ux0 - th * uy0) * inv, uy = (uy0 + th * ux0) * inv;
    const double start = NeighbourList::bound_from(base, x0 - bx, y0 - by, ux0 - bux, uy0 - buy, a, ba);
    const double after = NeighbourList::bound_from(base, x0 + dx - bx, y0 + dy - by, ux - bux, uy - buy, a, ba);
    const double bound = start + NeighbourList::turn_move_bound(dx, dy, th, a);
    ASSERT_LE(after, bound * (1 + 1e-12)) << "n " << n << " theta " << th << " move " << dx << ", " << dy;
    if (th != 0) tightest = std::min(tightest, (bound - after) / (a * std::fabs(th)));
  }
  EXPECT_LT(tightest, 0.05);  // the turn term is nearly used up somewhere: the bound is not slack
}

TEST(Cells, ReorderPermutesEveryArrayAndDropsTheUnlisted) {
  // Big enough for the copies to split across threads (65,536 cells), with a reused scratch.
  Cells c;
  const std::size_t n = 70000;
  for (std::size_t i = 0; i < n; ++i) {
    const double v = static_cast<double>(i);
    c.add(v, 2 * v, 3 * v, 4 * v, 5 * v, 6 * v, 7 * v, static_cast<std::int64_t>(i) + 100);
    c.frozen.back() = i % 3 == 0 ? 1 : 0;
    c.check_x.back() = 8 * v; c.check_y.back() = 9 * v; c.check_ux.back() = 10 * v; c.check_uy.back() = 11 * v;
    c.frozen_overlap.back() = 12 * v;
  }
  std::vector<std::uint32_t> perm;  // reversed, every fifth cell dropped
  for (std::size_t k = n; k-- > 0;)
    if (k % 5 != 2) perm.push_back(static_cast<std::uint32_t>(k));
  Cells::ReorderScratch scratch;
  for (int round = 0; round < 2; ++round) {
    const Cells before = c;
    c.reorder(perm, scratch);
    ASSERT_EQ(c.size(), perm.size());
    for (std::size_t k = 0; k < perm.size(); ++k) {
      const std::uint32_t o = perm[k];
      ASSERT_EQ(c.x[k], before.x[o]); ASSERT_EQ(c.y[k], before.y[o]); ASSERT_EQ(c.ux[k], before.ux[o]);
      ASSERT_EQ(c.uy[k], before.uy[o]); ASSERT_EQ(c.length[k], before.length[o]); ASSERT_EQ(c.mass[k], before.mass[o]);
      ASSERT_EQ(c.div_length[k], before.div_length[o]); ASSERT_EQ(c.frozen[k], before.frozen[o]);
      ASSERT_EQ(c.id[k], before.id[o]); ASSERT_EQ(c.check_x[k], before.check_x[o]);
      ASSERT_EQ(c.check_y[k], before.check_y[o]); ASSERT_EQ(c.check_ux[k], before.check_ux[o]);
      ASSERT_EQ(c.check_uy[k], before.check_uy[o]); ASSERT_EQ(c.frozen_overlap[k], before.frozen_overlap[o]);
    }
    // The second round keeps the cells (perm over the smaller colony: reversed again).
    perm.clear();
    for (std::size_t k = c.size(); k-- > 0;) perm.push_back(static_cast<std::uint32_t>(k));
  }
}

}  // namespace
}  // namespace colony
