#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/mechanics/geometry.hpp"

namespace colony {
namespace {

// Brute force: dense sampling of s, with the exact best t for each s.
double brute_distance(double dx, double dy, double uix, double uiy, double ai, double ujx,
                      double ujy, double aj) {
  double best = 1e300;
  const int n = 4000;
  for (int k = 0; k <= n; ++k) {
    const double s = ai == 0 ? 0 : -ai + 2 * ai * k / n;
    const double px = dx + s * uix, py = dy + s * uiy;
    const double t = std::clamp(px * ujx + py * ujy, -aj, aj);
    best = std::min(best, std::hypot(px - t * ujx, py - t * ujy));
  }
  return best;
}

double dist(const SegmentPair& p) { return std::hypot(p.dx, p.dy); }

// Exact reference: 0 if the segments cross, else the least of the four end-point-to-segment
// distances (in 2D the closest pair of two disjoint segments has an end point in it).
double point_to_segment(double px, double py, double cx, double cy, double ux, double uy, double a) {
  const double t = std::clamp((px - cx) * ux + (py - cy) * uy, -a, a);
  return std::hypot(px - cx - t * ux, py - cy - t * uy);
}
double exact_distance(double dx, double dy, double uix, double uiy, double ai, double ujx, double ujy, double aj) {
  // Segment i centred at (dx, dy), j at the origin.
  auto side = [](double ax, double ay, double bx, double by, double px, double py) {
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
  };
  const double i0x = dx - ai * uix, i0y = dy - ai * uiy, i1x = dx + ai * uix, i1y = dy + ai * uiy;
  const double j0x = -aj * ujx, j0y = -aj * ujy, j1x = aj * ujx, j1y = aj * ujy;
  const double d1 = side(j0x, j0y, j1x, j1y, i0x, i0y), d2 = side(j0x, j0y, j1x, j1y, i1x, i1y);
  const double d3 = side(i0x, i0y, i1x, i1y, j0x, j0y), d4 = side(i0x, i0y, i1x, i1y, j1x, j1y);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return 0.0;
  return std::min({point_to_segment(i0x, i0y, 0, 0, ujx, ujy, aj), point_to_segment(i1x, i1y, 0, 0, ujx, ujy, aj),
                   point_to_segment(j0x, j0y, dx, dy, uix, uiy, ai), point_to_segment(j1x, j1y, dx, dy, uix, uiy, ai)});
}

TEST(ClosestPoints, MatchesBruteForceOnRandomPairs) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-3, 3), ang(0, 2 * M_PI), len(0, 2);
  for (int trial = 0; trial < 2000; ++trial) {
    const double ti = ang(rng), tj = ang(rng);
    const double ai = len(rng), aj = len(rng);
    const double dx = u(rng), dy = u(rng);
    const auto p = closest_points_on_segments(dx, dy, std::cos(ti), std::sin(ti), ai, std::cos(tj), std::sin(tj), aj);
    const double b = brute_distance(dx, dy, std::cos(ti), std::sin(ti), ai, std::cos(tj), std::sin(tj), aj);
    // Never below the true minimum (brute force samples s finely, so it may sit a hair above).
    EXPECT_GE(dist(p), b - 2e-3) << trial;
    // Exact outside the parallel blend; inside it (sin^2 < kParallelBlendSin2) the contact is moved towards
    // the middle of the overlap, which costs at most the overlap length times sin(angle).
    const double sin2 = std::pow(std::sin(ti - tj), 2);
    const double allowed = sin2 < kParallelBlendSin2 ? 2 * std::min(ai, aj) * std::sqrt(sin2) : 0.0;
    EXPECT_LE(dist(p), b + allowed + 1e-9) << trial;
    // The neighbour list's variant is exact everywhere (a lower bound of every blend).
    const auto x = closest_points_on_segments(dx, dy, std::cos(ti), std::sin(ti), ai, std::cos(tj), std::sin(tj), aj, kExactDistance);
    EXPECT_GE(dist(x), b - 2e-3) << trial;
    EXPECT_LE(dist(x), b + 1e-9) << trial;
    EXPECT_LE(dist(x), dist(p) + 1e-12) << trial;
    EXPECT_LE(std::fabs(p.s), ai + 1e-15);
    EXPECT_LE(std::fabs(p.t), aj + 1e-15);
  }
}

// The unblended pair (s_exact, t_exact) that every blend also returns: at the exact distance, on
// random pairs and on nearly and exactly parallel ones, where the blend moves the contact.
TEST(ClosestPoints, ExactPairIsAtTheExactDistance) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-3, 3), ang(0, 2 * M_PI), len(0, 2), tilt(-0.1, 0.1);
  auto exact_dist = [](const SegmentPair& p, double dx, double dy, double uix, double uiy, double ujx, double ujy) {
    return std::hypot(dx + p.s_exact * uix - p.t_exact * ujx, dy + p.s_exact * uiy - p.t_exact * ujy);
  };
  for (int trial = 0; trial < 3000; ++trial) {
    const double ti = ang(rng);
    // A third of the pairs at random angles, a third nearly parallel, a third exactly (anti)parallel.
    const double tj = trial % 3 == 0 ? ang(rng) : ti + (trial % 3 == 1 ? tilt(rng) : 0.0) + (trial % 2 ? M_PI : 0.0);
    const double ai = len(rng), aj = len(rng), dx = u(rng), dy = u(rng);
    const double uix = std::cos(ti), uiy = std::sin(ti), ujx = std::cos(tj), ujy = std::sin(tj);
    const double b = exact_distance(dx, dy, uix, uiy, ai, ujx, ujy, aj);
    EXPECT_NEAR(b, brute_distance(dx, dy, uix, uiy, ai, ujx, ujy, aj), 2e-3) << trial;  // the reference itself
    for (const double blend : {kParallelBlendSin2, 0.1, kExactDistance}) {
      const auto p = closest_points_on_segments(dx, dy, uix, uiy, ai, ujx, ujy, aj, blend);
      const double e = exact_dist(p, dx, dy, uix, uiy, ujx, ujy);
      EXPECT_NEAR(e, b, 1e-12) << trial;
      EXPECT_LE(e, dist(p) + 1e-12) << trial;  // the blended pair is never closer
      EXPECT_LE(std::fabs(p.s_exact), ai + 1e-15);
      EXPECT_LE(std::fabs(p.t_exact), aj + 1e-15);
    }
  }
}

TEST(ClosestPoints, ParallelOverlappingRodsUseMidpointOfOverlap) {
  // Two horizontal rods, j centred at origin [-1, 1], i centred at (1.5, 0.8) [0.5, 2.5].
  const auto p = closest_points_on_segments(1.5, 0.8, 1, 0, 1, 1, 0, 1);
  EXPECT_NEAR(dist(p), 0.8, 1e-12);
  // Overlap of x-intervals is [0.5, 1]: midpoint 0.75, i.e. s = 0.75 - 1.5 = -0.75.
  EXPECT_NEAR(p.s, -0.75, 1e-12);
  EXPECT_NEAR(p.t, 0.75, 1e-12);
}

TEST(ClosestPoints, AntiparallelAndCollinear) {
  // Collinear, end to end with a gap of 0.5: closest points are the facing ends.
  auto p = closest_points_on_segments(2.5, 0, -1, 0, 1, 1, 0, 1);
  EXPECT_NEAR(dist(p), 0.5, 1e-12);
  EXPECT_NEAR(p.t, 1.0, 1e-12);
  // Collinear and overlapping: distance 0.
  p = closest_points_on_segments(1.0, 0, 1, 0, 1, 1, 0, 1);
  EXPECT_NEAR(dist(p), 0.0, 1e-12);
}

TEST(ClosestPoints, TouchingEndsAndZeroLength) {
  // T-junction: i vertical with its lower end touching j's upper side.
  auto p = closest_points_on_segments(0.3, 1.5, 0, 1, 0.5, 1, 0, 1);
  EXPECT_NEAR(dist(p), 1.0, 1e-12);
  EXPECT_NEAR(p.s, -0.5, 1e-12);
  EXPECT_NEAR(p.t, 0.3, 1e-12);
  // Zero-length rods are spheres: the distance is between centres or to the segment.
  p = closest_points_on_segments(0.3, 0.4, 1, 0, 0, 0, 1, 0);
  EXPECT_NEAR(dist(p), 0.5, 1e-12);
  p = closest_points_on_segments(0.5, 0.7, 0.6, 0.8, 0, 1, 0, 1);
  EXPECT_NEAR(dist(p), 0.7, 1e-12);
}

TEST(ClosestPoints, SymmetricUnderSwapNearParallelToo) {
  // The contact pair must not depend on which rod the neighbour list puts first: swapping the
  // rods swaps s and t and flips the separation. Near-parallel pairs (inside the blend) most.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.5, 2.5), ang(0, 2 * M_PI), tilt(-0.15, 0.15), len(0, 2);
  int blended = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const double tj = ang(rng), ti = tj + (trial % 2 ? tilt(rng) : ang(rng)) + (trial % 4 == 1 ? M_PI : 0.0);
    const double ai = len(rng), aj = len(rng), dx = u(rng), dy = u(rng);
    const auto p = closest_points_on_segments(dx, dy, std::cos(ti), std::sin(ti), ai, std::cos(tj), std::sin(tj), aj);
    const auto q = closest_points_on_segments(-dx, -dy, std::cos(tj), std::sin(tj), aj, std::cos(ti), std::sin(ti), ai);
    blended += std::pow(std::sin(ti - tj), 2) < kParallelBlendSin2;
    EXPECT_NEAR(q.s, p.t, 1e-12) << trial;
    EXPECT_NEAR(q.t, p.s, 1e-12) << trial;
    EXPECT_NEAR(q.dx, -p.dx, 1e-12) << trial;
    EXPECT_NEAR(q.dy, -p.dy, 1e-12) << trial;
  }
  EXPECT_GT(blended, 1000);
}

TEST(ClosestPoints, ParallelAxesWhoseCosineRoundsAboveOne) {
  // Unit axes from cos/sin whose dot product rounds to just above 1 (two daughters on their
  // mother's axis): sin^2 = 1 - b^2 is then -2e-16, and the pair must still come out right,
  // for the exact distance (kExactDistance, the neighbour list's) as for the blend.
  int found = 0;
  for (int k = 0; k < 100000 && found < 20; ++k) {
    const double th = 1e-3 * k, ux = std::cos(th), uy = std::sin(th);
    if (ux * ux + uy * uy <= 1.0) continue;
    ++found;
    for (double blend : {kParallelBlendSin2, kExactDistance}) {
      // Side by side 0.4 apart and shifted 0.3 along the axis; end to end with a gap of 0.2.
      const auto p = closest_points_on_segments(0.3 * ux - 0.4 * uy, 0.3 * uy + 0.4 * ux, ux, uy, 1.0, ux, uy, 1.2, blend);
      EXPECT_NEAR(std::hypot(p.dx, p.dy), 0.4, 1e-9) << th;
      const auto q = closest_points_on_segments(2.4 * ux, 2.4 * uy, ux, uy, 1.0, ux, uy, 1.2, blend);
      EXPECT_NEAR(std::hypot(q.dx, q.dy), 0.2, 1e-9) << th;
    }
  }
  EXPECT_GT(found, 5);
}

TEST(ClosestPoints, ContinuousThroughParallel) {
  // Turning rod i through parallel and out of the blend on both sides (|angle| < 0.1): the
  // distance and the contact parameters change smoothly, while the exact closest pair jumps
  // from one end to the other at parallel (that is what the blend is for).
  double prev_s = 0, prev_d = 0, prev_exact = 0, exact_jump = 0;
  bool first = true;
  for (int k = -2000; k <= 2000; ++k) {
    const double th = k * 1e-4;
    const auto p = closest_points_on_segments(0.7, 0.9, std::cos(th), std::sin(th), 1.2, 1, 0, 1);
    if (!first) {
      EXPECT_LT(std::fabs(p.s - prev_s), 0.02) << th;
      EXPECT_LT(std::fabs(dist(p) - prev_d), 5e-4) << th;
    }
    const auto x = closest_points_on_segments(0.7, 0.9, std::cos(th), std::sin(th), 1.2, 1, 0, 1, kExactDistance);
    if (!first) exact_jump = std::max(exact_jump, std::fabs(x.s - prev_exact));
    prev_exact = x.s;
    prev_s = p.s;
    prev_d = dist(p);
    first = false;
  }
  EXPECT_GT(exact_jump, 0.5);  // one jump across the overlap (0.75 um here), against < 0.02 per step blended
}

}  // namespace
}  // namespace colony
