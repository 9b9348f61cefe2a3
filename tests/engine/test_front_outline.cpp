// The front measure sees whole rods: hand-placed rods with known profiles, and random rods
// against a brute-force outline in both frames.
#include "engine/scenes/front_outline.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "engine/agents2d/growth.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/scenes/scene.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using test::config_for;
constexpr double kPi = std::numbers::pi;

struct Rod {
  double x, y, ux, uy, length;
};

// Brute force: the capsule is the set of points within d/2 of its axis. Its top over a bin is
// the largest top of many axis disks at many abscissae (Cartesian: x; polar: the angle).
double brute_top(const Rod& r, double d, bool polar, double s_lo, double s_hi) {
  const double a = 0.5 * (r.length - d), R = 0.5 * d;
  double best = FrontOutline::kEmpty;
  constexpr int kAxis = 401, kS = 401;
  for (int j = 0; j < kS; ++j) {
    const double s = s_lo + (s_hi - s_lo) * j / (kS - 1);
    for (int i = 0; i < kAxis; ++i) {
      const double u = a > 0 ? -a + 2 * a * i / (kAxis - 1) : 0.0;
      const double px = r.x + u * r.ux, py = r.y + u * r.uy;
      if (!polar) {
        const double dx = s - px;
        if (std::fabs(dx) <= R) best = std::max(best, py + std::sqrt(R * R - dx * dx));
      } else {
        // The far point where the ray at angle s leaves the disk around p.
        const double ex = std::cos(s), ey = std::sin(s);
        const double along = px * ex + py * ey, off = px * ey - py * ex;
        if (std::fabs(off) <= R && along + std::sqrt(R * R - off * off) >= 0)
          best = std::max(best, along + std::sqrt(R * R - off * off));
      }
    }
  }
  return best;
}

TEST(FrontOutline, AFlatRodAlongTheFrontMarksEveryBinItCovers) {
  // d = 1, bins of width 1 across a periodic width of 10; a rod lying flat at y = 10 from
  // x = 2 to x = 6: bins 2..5 reach y = 10.5, and the bin it only touches at x = 6 stays empty.
  FrontOutline f(FrontOutline::Frame::Cartesian, 0.0, 1.0, 10, true);
  f.add_capsule(4.0, 10.0, 1.0, 0.0, 4.0, 1.0);
  for (int k = 0; k < 10; ++k) {
    if (k >= 2 && k <= 5) EXPECT_DOUBLE_EQ(f.heights()[k], 10.5) << "bin " << k;
    else EXPECT_EQ(f.heights()[k], FrontOutline::kEmpty) << "bin " << k;
  }
  // The same rod across the periodic boundary (centre x = 9.5: from 7.5 to 11.5 = 1.5).
  FrontOutline w(FrontOutline::Frame::Cartesian, 0.0, 1.0, 10, true);
  w.add_capsule(9.5, 10.0, 1.0, 0.0, 4.0, 1.0);
  for (int k : {7, 8, 9, 0, 1}) EXPECT_DOUBLE_EQ(w.heights()[k], 10.5) << "bin " << k;
  for (int k : {2, 3, 4, 5, 6}) EXPECT_EQ(w.heights()[k], FrontOutline::kEmpty) << "bin " << k;
}

TEST(FrontOutline, ARowOfFlatRodsIsAFlatFrontInTheStripScene) {
  // Five rods of length 4 end to end across a 20 um strip at y = 30: h(x) = 30.5 everywhere,
  // roughness exactly 0. Measured from the upper tips only, 15 of the 20 bins were empty and
  // the profile said nothing about where the rods lie.
  const RunConfig cfg = config_for("strip2d", {{"params", {{"width", 20}}}});
  const auto scene = make_scene(cfg);
  const double d = cfg.physics.diameter;
  ASSERT_EQ(d, 1.0);
  Cells c;
  for (int i = 0; i < 5; ++i) c.add(2.0 + 4 * i, 30.0, 1.0, 0.0, 4.0, rod_area(4.0, d), 4.0, i);
  const FrontProfile p = scene->measure_front(c, CellView{});
  ASSERT_EQ(p.height.size(), 20u);
  for (double h : p.height) EXPECT_DOUBLE_EQ(h, 30.5);
  EXPECT_DOUBLE_EQ(p.mean, 30.5);
  EXPECT_EQ(p.roughness, 0.0);
  // One rod standing up in the middle of the row (x from 10 to 11, top at 33.5) raises its
  // own bin only.
  c.add(10.5, 32.0, 0.0, 1.0, 3.0, rod_area(3.0, d), 4.0, 5);
  const FrontProfile q = scene->measure_front(c, CellView{});
  ASSERT_EQ(q.height.size(), 20u);
  for (int k = 0; k < 20; ++k) EXPECT_DOUBLE_EQ(q.height[k], k == 10 ? 33.5 : 30.5) << "bin " << k;
}

TEST(FrontOutline, ATiltedRodHasTheProfileOfItsOutline) {
  // A rod at 45 degrees, centre (5, 5), axis half-length a = 2, d = 1: its upper long side is
  // the line y = x + sqrt(2)/2 for x up to the upper end's disk, whose top (5 + sqrt 2, 5 +
  // sqrt 2 + 1/2) lies in bin 6.
  const double s2 = std::sqrt(2.0), u = 1 / s2;
  FrontOutline f(FrontOutline::Frame::Cartesian, 0.0, 1.0, 12, false);
  f.add_capsule(5.0, 5.0, u, u, 5.0, 1.0);
  EXPECT_NEAR(f.heights()[4], 5.0 + 0.5 * s2, 1e-12);  // the side at x = 5
  EXPECT_NEAR(f.heights()[5], 6.0 + 0.5 * s2, 1e-12);  // the side at x = 6
  EXPECT_NEAR(f.heights()[6], 5.0 + s2 + 0.5, 1e-12);  // the top of the upper disk
}

TEST(FrontOutline, RandomRodsMatchABruteForceOutlineInBothFrames) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  const double d = 1.0;
  for (int trial = 0; trial < 40; ++trial) {
    const double ang = 2 * kPi * U(rng), len = 1.0 + 4 * U(rng);
    // Cartesian: bins of width 0.7 over [0, 14), non-periodic.
    const Rod r{3 + 8 * U(rng), 10 * U(rng), std::cos(ang), std::sin(ang), len};
    FrontOutline c(FrontOutline::Frame::Cartesian, 0.0, 0.7, 20, false);
    c.add_capsule(r.x, r.y, r.ux, r.uy, r.length, d);
    // Polar: 90 bins around the origin; rods from next to the origin to r = 30, and some
    // holding the origin.
    const double rr = trial < 4 ? 0.3 * U(rng) : 1 + 29 * U(rng), th = 2 * kPi * U(rng);
    const Rod q{rr * std::cos(th), rr * std::sin(th), std::cos(ang), std::sin(ang), len};
    const int nb = 90;
    FrontOutline p(FrontOutline::Frame::Polar, -kPi, 2 * kPi / nb, nb, true);
    p.add_capsule(q.x, q.y, q.ux, q.uy, q.length, d);
    for (int k = 0; k < 20; ++k) {
      const double want = brute_top(r, d, false, 0.7 * k, 0.7 * (k + 1));
      if (want == FrontOutline::kEmpty) {
        // Missed by the brute force's samples only if the rod barely enters the bin.
        if (c.heights()[k] != FrontOutline::kEmpty) {
          EXPECT_LT(std::min(std::fabs(r.x - 0.7 * k), std::fabs(r.x - 0.7 * (k + 1))), r.length);
        }
        continue;
      }
      EXPECT_NEAR(c.heights()[k], want, 2e-4) << "trial " << trial << " bin " << k;
    }
    for (int k = 0; k < nb; ++k) {
      const double want = brute_top(q, d, true, -kPi + 2 * kPi * k / nb, -kPi + 2 * kPi * (k + 1) / nb);
      if (want == FrontOutline::kEmpty) continue;
      EXPECT_NEAR(p.heights()[k], want, 2e-4 * (1 + rr)) << "trial " << trial << " bin " << k << " r " << rr;
    }
  }
}

TEST(FrontOutline, ATangentialRodAtRadiusR) {
  // A rod lying along the circle r = 20 (axis tangent at (20, 0)), a = 1.5, d = 1: at angle
  // theta its upper side (offset 1/2 outwards, the line x = 20.5) reaches 20.5 / cos(theta),
  // and the end disks reach furthest at their own angles, sqrt(20^2 + 1.5^2) + 1/2.
  const int nb = 2000;
  const double w = 2 * kPi / nb;
  FrontOutline p(FrontOutline::Frame::Polar, -kPi, w, nb, true);
  p.add_capsule(20.0, 0.0, 0.0, 1.0, 4.0, 1.0);
  const double tip = std::atan2(1.5, 20.0);
  const int k_tip = static_cast<int>(std::floor((tip + kPi) / w));
  EXPECT_NEAR(p.heights()[k_tip], std::hypot(20.0, 1.5) + 0.5, 1e-12);
  const int k_mid = nb / 2 + 10;  // angles 10 w .. 11 w, inside the side's span
  EXPECT_NEAR(p.heights()[k_mid], 20.5 / std::cos(11 * w), 1e-9);
}

}  // namespace
}  // namespace colony
