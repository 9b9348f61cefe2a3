// Closest points of two segments in 2D: the geometric core of the rod contact model.
//
// A rod (spherocylinder) of diameter d has an axis segment r +- a u, a = (l - d)/2. Two rods
// touch when the distance between their axis segments is below d. The routine below is the
// clamped two-pass solution (Ericson, Real-Time Collision Detection, 5.1.9) with one change:
// for nearly parallel axes, whose closest pair is not unique, it blends continuously towards
// the midpoint of the overlapping interval, so that the contact point (and the torque) does
// not jump between end points as two rods pass through parallel (docs/MODEL_NOTES.md). The
// blend treats the two rods alike: swapping them swaps s and t and nothing else.
#pragma once

#include <algorithm>
#include <cmath>

namespace colony {

struct SegmentPair {
  double s;   // parameter on segment i, in [-a_i, a_i] (um)
  double t;   // parameter on segment j, in [-a_j, a_j] (um)
  double dx;  // p_i - p_j, x (um)
  double dy;  // p_i - p_j, y (um)
  // The unblended pair: a closest pair of points, so |r_i - r_j + s_exact u_i - t_exact u_j| is
  // the exact distance of the two axes (the blended pair is never closer).
  double s_exact;
  double t_exact;
};

// Below this value of sin^2(angle) the parallel-midpoint blend starts (angle ~ 0.1 rad; the
// default of params.parallel_blend_sine, docs/MODEL_NOTES.md says why).
inline constexpr double kParallelBlendSin2 = 1e-2;

// A blend so narrow that the routine returns the exact closest points (for exactly parallel
// axes, the midpoint of the overlap, which is one of them): the neighbour list's distance, a
// lower bound of the blended distance for any blend.
inline constexpr double kExactDistance = 1e-300;

inline double clamp_sym(double v, double a) { return std::min(std::max(v, -a), a); }

// The exact closest pair's parameters (s on i, t on j; unique unless parallel) from b = u_i.u_j,
// e = u_i.(r_i - r_j), f = u_j.(r_i - r_j): the stationary point along s, clamped, the closest
// t to it, clamped, and the closest s to that.
struct ExactParams {
  double s, t;
};
inline ExactParams exact_closest_params(double b, double e, double f, double ai, double aj) {
  const double denom = 1.0 - b * b;  // sin^2(angle) >= 0
  const double s_gen = clamp_sym((b * f - e) / std::max(denom, 1e-300), ai);
  const double t1 = clamp_sym(f + b * s_gen, aj);
  return {clamp_sym(b * t1 - e, ai), t1};
}

// Segment i: centre (0,0) + offset (dx, dy) = r_i - r_j; axis (uix, uiy), half-length ai.
// Segment j: centre at the origin, axis (ujx, ujy), half-length aj. Axes are unit vectors.
// Inline and branch-free so that the pair loop vectorises.
// blend_sin2: sin^2 of the angle below which the blend starts (a contact-model parameter,
// params.parallel_blend_sine squared; the default is kParallelBlendSin2).
inline SegmentPair closest_points_on_segments(double dx, double dy, double uix, double uiy,
                                              double ai, double ujx, double ujy, double aj,
                                              double blend_sin2 = kParallelBlendSin2) {
  const double b = uix * ujx + uiy * ujy;   // cos(angle)
  const double e = uix * dx + uiy * dy;     // u_i . (r_i - r_j)
  const double f = ujx * dx + ujy * dy;     // u_j . (r_i - r_j)
  const double denom = 1.0 - b * b;         // sin^2(angle) >= 0
  const ExactParams ex = exact_closest_params(b, e, f, ai, aj);
  const double s1 = ex.s, t1 = ex.t;
  // Parallel limit: the midpoint of the overlap of the two axes, on each axis (the part of i's
  // axis that j's projects onto, and the reverse), clamped to the facing ends when the
  // projections do not overlap. For parallel axes the two points face each other.
  const double reach_i = std::fabs(b) * aj, reach_j = std::fabs(b) * ai;
  const double s_par = clamp_sym(0.5 * (std::max(-ai, -e - reach_i) + std::min(ai, -e + reach_i)), ai);
  const double t_par = clamp_sym(0.5 * (std::max(-aj, f - reach_j) + std::min(aj, f + reach_j)), aj);
  // The same blend on both axes, so that the pair is the same whichever rod comes first (a
  // blend on i's parameter with t derived from it made the force depend on the list's
  // orientation of the pair, by up to 28% on light contacts).
  // Clamped below too: for parallel unit axes b^2 can round to just above 1 (denom -2e-16),
  // and with kExactDistance's 1e300 an unclamped weight threw s to 1e284 (a pair of daughters
  // lost from the neighbour list that way interpenetrated unseen).
  const double w = std::clamp(denom * (1.0 / blend_sin2), 0.0, 1.0);
  const double s = w * s1 + (1.0 - w) * s_par;
  const double t = w * t1 + (1.0 - w) * t_par;
  return {s, t, dx + s * uix - t * ujx, dy + s * uiy - t * ujy, s1, t1};
}

}  // namespace colony
