#include "validation/travelling_wave.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace colony::validation {
namespace {

template <std::size_t N>
using Vec = std::array<double, N>;

// Every shot decides within this many steps; more means a parameter far outside the models'.
constexpr long kMaxSteps = 50'000'000;
// Added to each component's error scale: the control is relative, but a component that is
// exactly zero must not divide by zero.
constexpr double kTinyScale = 1e-300;

void require(bool ok, const char* where, const char* what, double value) {
  if (ok) return;
  char b[192];
  std::snprintf(b, sizeof b, "%s: %s (got %.6g)", where, what, value);
  throw std::invalid_argument(b);
}

// One Dormand-Prince 5(4) step of the autonomous y' = f(y) from y (k1 = f(y)): the fifth-order
// solution, its derivative (the next step's k1) and the difference from the fourth-order one.
template <std::size_t N, class Rhs>
Vec<N> dopri_step(const Rhs& f, const Vec<N>& y, const Vec<N>& k1, double h, Vec<N>& k7, Vec<N>& err) {
  Vec<N> t, k2, k3, k4, k5, k6, out;
  for (std::size_t i = 0; i < N; ++i) t[i] = y[i] + h * (k1[i] / 5);
  k2 = f(t);
  for (std::size_t i = 0; i < N; ++i) t[i] = y[i] + h * (3.0 / 40 * k1[i] + 9.0 / 40 * k2[i]);
  k3 = f(t);
  for (std::size_t i = 0; i < N; ++i) t[i] = y[i] + h * (44.0 / 45 * k1[i] - 56.0 / 15 * k2[i] + 32.0 / 9 * k3[i]);
  k4 = f(t);
  for (std::size_t i = 0; i < N; ++i)
    t[i] = y[i] + h * (19372.0 / 6561 * k1[i] - 25360.0 / 2187 * k2[i] + 64448.0 / 6561 * k3[i] - 212.0 / 729 * k4[i]);
  k5 = f(t);
  for (std::size_t i = 0; i < N; ++i)
    t[i] = y[i] + h * (9017.0 / 3168 * k1[i] - 355.0 / 33 * k2[i] + 46732.0 / 5247 * k3[i] + 49.0 / 176 * k4[i] -
                       5103.0 / 18656 * k5[i]);
  k6 = f(t);
  for (std::size_t i = 0; i < N; ++i)
    out[i] = y[i] + h * (35.0 / 384 * k1[i] + 500.0 / 1113 * k3[i] + 125.0 / 192 * k4[i] - 2187.0 / 6784 * k5[i] +
                         11.0 / 84 * k6[i]);
  k7 = f(out);
  for (std::size_t i = 0; i < N; ++i)
    err[i] = h * (71.0 / 57600 * k1[i] - 71.0 / 16695 * k3[i] + 71.0 / 1920 * k4[i] - 17253.0 / 339200 * k5[i] +
                  22.0 / 525 * k6[i] - 1.0 / 40 * k7[i]);
  return out;
}

template <std::size_t N>
struct Track {
  Vec<N> y;       // where done() said stop
  Vec<N> before;  // the start of the last accepted step, of size h_last
  double h_last = 0;
};

// Integrates y' = f(y) from y (first step h) under the relative tolerance rtol, max norm, until
// done(y) holds after an accepted step. A non-finite trial (a stage beyond the model's range,
// e.g. rho < 0) is a rejected step.
template <std::size_t N, class Rhs, class Done>
Track<N> integrate(const Rhs& f, Vec<N> y, double h, double rtol, const Done& done) {
  Track<N> track;
  Vec<N> k1 = f(y), k7, err;
  for (long step = 0; step < kMaxSteps; ++step) {
    const Vec<N> next = dopri_step(f, y, k1, h, k7, err);
    double e = 0;
    for (std::size_t i = 0; i < N; ++i)
      e = std::max(e, std::fabs(err[i]) / (kTinyScale + rtol * std::max(std::fabs(y[i]), std::fabs(next[i]))));
    if (!(e <= 1)) {
      h *= std::isfinite(e) ? std::max(0.2, 0.9 * std::pow(e, -0.2)) : 0.25;
      continue;
    }
    track.before = y;
    track.h_last = h;
    y = next;
    k1 = k7;
    if (done(y)) {
      track.y = y;
      return track;
    }
    h *= e > 0 ? std::min(5.0, 0.9 * std::pow(e, -0.2)) : 5.0;
  }
  throw std::runtime_error("travelling_wave: a shot did not decide within the step limit");
}

// The state where event(y) first reaches 0 inside the last accepted step (event < 0 at its
// start, >= 0 at its end): bisection on the step length, each trial one step from its start,
// as accurate as the accepted step (its error falls with h).
template <std::size_t N, class Rhs, class Event>
Vec<N> locate(const Rhs& f, const Track<N>& t, const Event& event) {
  const Vec<N> k1 = f(t.before);
  Vec<N> k7, err, at = t.y;
  double lo = 0, hi = t.h_last;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * t.h_last; ++i) {
    const double mid = 0.5 * (lo + hi);
    const Vec<N> y = dopri_step(f, t.before, k1, mid, k7, err);
    if (event(y) < 0) {
      lo = mid;
    } else {
      hi = mid;
      at = y;
    }
  }
  return at;
}

// Root of the increasing F on [lo, hi], F(lo) < 0 < F(hi): Illinois regula falsi, to a relative
// width `rel`.
template <class F>
double illinois(const F& fn, double lo, double hi, double flo, double fhi, double rel) {
  int side = 0;
  for (int it = 0; it < 200 && hi - lo > rel * std::fabs(hi); ++it) {
    double x = hi - fhi * (hi - lo) / (fhi - flo);
    if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
    const double fx = fn(x);
    if (fx == 0) return x;
    if (fx < 0) {
      lo = x, flo = fx;
      if (side == -1) fhi *= 0.5;
      side = -1;
    } else {
      hi = x, fhi = fx;
      if (side == 1) flo *= 0.5;
      side = 1;
    }
  }
  return hi - fhi * (hi - lo) / (fhi - flo);
}

// ---- compressible, G -> infinity ---------------------------------------------------------------

enum class Shot { TooSmall, TooLarge };

// The D = 0 wave shot from the edge into the colony with a trial Lambda. In (x, c, p) the edge is
// singular (rho - 1 = p^(2/3) ~ |x|^(2/3)), so the variables are u = p^(1/3) and tau with
// d(-x) = 3 u^2 dtau:
//   du/dtau = Lambda q,   dc/dtau = -3 u^2 rho f(c),   rho = 1 / (1 - u^2),
//   q = rho - (1 - c) / beta = ((u^2 - (1 - beta)) / (1 - u^2) + c) / beta   (rho u / (v rho0)),
// smooth from u = 0, c = 1 on. The bulk (c = 0, u^2 = 1 - beta) is a saddle; both ways of missing
// it are final: q <= 0 (Lambda too small: q only falls after, as rho falls and 1 - c rises) or
// rho >= 1 / beta while q > 0 (too large: then q > 0 for ever). q is written through
// u^2 - (1 - beta) so that no cancellation hides how near the saddle a shot passes.
Shot shoot_limit(double lambda, double beta, double K, double rtol) {
  const double ui = std::sqrt(1 - beta);
  const auto q_of = [&](const Vec<2>& y) {
    const double u = y[0];
    return ((u - ui) * (u + ui) / (1 - u * u) + y[1]) / beta;
  };
  const auto rhs = [&](const Vec<2>& y) -> Vec<2> {
    const double u = y[0], c = y[1];
    return {lambda * q_of(y), -3 * u * u / (1 - u * u) * c / (K + c)};
  };
  Shot shot = Shot::TooSmall;
  const auto done = [&](const Vec<2>& y) {
    if (y[0] >= ui) return shot = Shot::TooLarge, true;
    if (q_of(y) <= 0) return shot = Shot::TooSmall, true;
    return false;
  };
  integrate<2>(rhs, {0.0, 1.0}, 1e-6 * ui / lambda, rtol, done);
  return shot;
}

double f_c0(double K) { return 1 / (1 + K); }

void check_compressible(const char* where, double beta, double K, double rtol) {
  require(beta > 0 && beta < 1, where, "beta must be in (0, 1)", beta);
  require(K > 0 && std::isfinite(K), where, "K = c_half / c0 must be positive", K);
  require(rtol >= 1e-14 && rtol <= 1e-4, where, "rtol must be in [1e-14, 1e-4]", rtol);
}

// ---- compressible, finite G --------------------------------------------------------------------

// Edge mismatch (delta/g) c' + c - 1 of the diffusive wave of trial g (decreasing in g), shot
// from the bulk to the edge. Units: v / V = g with V = sqrt(E phi f(c0) / (mu rho0)),
// x = xi phi / V, delta = 1 / (G f(c0)):
//   (delta / beta) c'' + (g / beta) c' = rho f(c),
//   p' = -g f(c0) (rho - (1 - c - (delta / g) c') / beta),    rho = 1 / (1 - p^(2/3)),
// the second from mass, rho (u - v) = (phi / k) (D c' + v c - v c0), whose constant the edge
// fixes (rho = rho0, u = v, and ahead D c' = v (c0 - c)). The bulk (c = 0, p = (1 - beta)^(3/2)) has
// one unstable direction forward (the c tail, rate lambda), so the shot from it is unique and its
// errors decay (the other c mode and the p mode are stable forward). A shot whose q = -p' / (g f0)
// reached 0 would never get to the edge; none did over beta 0.01-0.99, G 20-2e4, g 0.005-3, and
// such a shot is counted on the fast side (mismatch -1, which keeps the bracket right).
// delta = 0 is compressible_g_limit's problem (x there = x here beta / g).
double edge_mismatch(double g, double beta, double K, double G, double rtol) {
  const double f0 = f_c0(K), delta = 1 / (G * f0), eps = 1 - beta, p_bulk = eps * std::sqrt(eps);
  // The state is (c, c', z = p - p_bulk): deep inside z ~ c and q ~ c are tiny differences of
  // O(1 / beta) numbers, which p itself would lose (at beta = 0.01 the start's q came out < 0).
  // excess(z) = p^(2/3) - (1 - beta), so rho - 1 / beta = excess / (beta (beta - excess)).
  const auto excess = [&](double z) {
    if (std::fabs(z) < 0.5 * p_bulk) return eps * std::expm1(2.0 / 3 * std::log1p(z / p_bulk));
    const double s = std::cbrt(p_bulk + z);  // even extension below p = 0: trial stages may step past the edge
    return s * s - eps;
  };
  const auto q_of = [&](const Vec<3>& y) {
    const double x = excess(y[2]);
    return (x / (beta - x) + y[0] + delta / g * y[1]) / beta;
  };
  const auto rhs = [&](const Vec<3>& y) -> Vec<3> {
    const double c = y[0], w = y[1];
    return {w, (beta / (beta - excess(y[2])) * c / (K + c) - g * w) / delta, -g * f0 * q_of(y)};
  };
  // The unstable direction: delta lambda^2 + g lambda = 1 / K (f ~ c / K, rho = 1 / beta), and
  // the z component from the linearised p' with drho/dp = (2/3) p^(-1/3) rho^2.
  const double lambda = 2 / (K * (g + std::sqrt(g * g + 4 * delta / K)));
  const double drho = (2.0 / 3) / (std::sqrt(eps) * beta * beta);
  const double dz = -g * f0 * (1 + delta * lambda / g) / (beta * (lambda + g * f0 * drho));
  const double a = 1e-9 * K;
  const auto edge = [&](const Vec<3>& y) { return -(p_bulk + y[2]); };  // p >= 0 until the edge
  bool stalled = false;
  const auto done = [&](const Vec<3>& y) {
    if (edge(y) >= 0) return true;
    if (q_of(y) <= 0) return stalled = true, true;
    return false;
  };
  const Track<3> t = integrate<3>(rhs, {a, lambda * a, dz * a}, 1e-3 / lambda, rtol, done);
  if (stalled) return -1;
  const Vec<3> e = locate<3>(rhs, t, edge);
  return delta / g * e[1] + e[0] - 1;
}

// ---- incompressible, beta = 1 ------------------------------------------------------------------

void check_incompressible(const char* where, const IncompressibleParams& p) {
  require(p.D > 0 && std::isfinite(p.D), where, "D must be positive", p.D);
  require(p.phi > 0 && std::isfinite(p.phi), where, "phi must be positive", p.phi);
  require(p.c0 > 0 && std::isfinite(p.c0), where, "c0 must be positive", p.c0);
  require(p.c_half > 0 && std::isfinite(p.c_half), where, "c_half must be positive", p.c_half);
  require(std::fabs(p.k_rho0 / (p.phi * p.c0) - 1) < 1e-12, where,
          "needs beta = 1: k_rho0 / (phi c0) must be 1", p.k_rho0 / (p.phi * p.c0));
}

}  // namespace

double compressible_lambda_limit(double beta, double K, double rtol) {
  check_compressible("compressible_lambda_limit", beta, K, rtol);
  const auto shoot = [&](double l) { return shoot_limit(l, beta, K, rtol); };
  // The beta -> 1 asymptote, then doubling or halving to a bracket.
  const double eps = 1 - beta;
  double lo = eps * std::sqrt(eps) / (K + 0.5), hi = lo;
  if (shoot(lo) == Shot::TooLarge) {
    do lo *= 0.5;
    while (shoot(lo) == Shot::TooLarge);
    hi = 2 * lo;
  } else {
    do hi *= 2;
    while (shoot(hi) == Shot::TooSmall);
    lo = 0.5 * hi;
  }
  // Bisection: the shot's outcome is all that is known, and it is exact for each trial.
  while (hi - lo > 0.1 * rtol * hi) {
    const double mid = 0.5 * (lo + hi);
    (shoot(mid) == Shot::TooSmall ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double compressible_g_limit(double beta, double K, double rtol) {
  return std::sqrt(compressible_lambda_limit(beta, K, rtol) * beta / f_c0(K));
}

double compressible_g_prefactor(double K) {
  require(K > 0 && std::isfinite(K), "compressible_g_prefactor", "K = c_half / c0 must be positive", K);
  return 1 / std::sqrt((K + 0.5) * f_c0(K));
}

double compressible_g(double beta, double K, double G, double rtol) {
  check_compressible("compressible_g", beta, K, rtol);
  require(G > 0 && std::isfinite(G), "compressible_g", "G = E / (mu D rho0) must be positive", G);
  const auto F = [&](double g) { return -edge_mismatch(g, beta, K, G, rtol); };
  // From the G -> infinity asymptote, widened both ways to a bracket.
  double lo = compressible_g_prefactor(K) * std::pow(1 - beta, 0.75), hi = lo;
  double flo = F(lo), fhi = flo;
  while (flo >= 0) lo *= 0.5, flo = F(lo);
  while (fhi <= 0) hi *= 1.5, fhi = F(hi);
  return illinois(F, lo, hi, flo, fhi, 0.1 * rtol);
}

IncompressibleWave incompressible_beta1_wave(const IncompressibleParams& p, double v, double rtol) {
  check_incompressible("incompressible_beta1_wave", p);
  require(v > 0 && std::isfinite(v), "incompressible_beta1_wave", "v must be positive (um/h)", v);
  require(rtol >= 1e-14 && rtol <= 1e-4, "incompressible_beta1_wave", "rtol must be in [1e-14, 1e-4]", rtol);
  // Deep inside c << c_half: D c'' + v c' = (k rho0 / c_half) c, c ~ exp(sigma xi), sigma > 0
  // (written without the cancellation of (-v + sqrt(v^2 + 4 D k rho0 / c_half)) / (2 D)).
  const double s = p.k_rho0 / p.c_half;
  const double sigma = 2 * s / (v + std::sqrt(v * v + 4 * p.D * s));
  // State: c, c', int c, int f, the integrals starting with their exponential tails.
  const double a = 1e-9 * p.c_half;
  const auto rhs = [&](const Vec<4>& y) -> Vec<4> {
    const double f = y[0] / (p.c_half + y[0]);
    return {y[1], (p.k_rho0 * f - v * y[1]) / p.D, y[0], f};
  };
  // The front is where the orbit meets the layer ahead: D c' = v (c0 - c). Below it D c' < v (c0 - c).
  const auto meet = [&](const Vec<4>& y) { return p.D * y[1] - v * (p.c0 - y[0]); };
  const Track<4> t = integrate<4>(rhs, {a, sigma * a, a / sigma, a / (p.c_half * sigma)}, 1e-3 / sigma, rtol,
                                  [&](const Vec<4>& y) { return meet(y) >= 0; });
  const Vec<4> e = locate<4>(rhs, t, meet);
  return {v, e[0] / p.c0, e[2], (p.c0 - e[0]) * p.D / v, e[3]};
}

double incompressible_beta1_speed(const IncompressibleParams& p, double x0_initial_um, double rtol) {
  check_incompressible("incompressible_beta1_speed", p);
  require(x0_initial_um > 0 && std::isfinite(x0_initial_um), "incompressible_beta1_speed",
          "x0_initial must be positive (um)", x0_initial_um);
  const double target = p.c0 * x0_initial_um;
  const auto F = [&](double v) { return incompressible_beta1_wave(p, v, rtol).conserved() - target; };
  // Without diffusion int c = (v / k rho0) int_0^c0 c / f dc = v c0 (c_half + c0 / 2) / (k rho0).
  double lo = x0_initial_um * p.k_rho0 / (p.c_half + 0.5 * p.c0), hi = lo;
  double flo = F(lo), fhi = flo;
  while (flo >= 0) lo /= 1.25, flo = F(lo);
  while (fhi <= 0) hi *= 1.25, fhi = F(hi);
  return illinois(F, lo, hi, flo, fhi, 0.1 * rtol);
}

double incompressible_beta1_speed(double D_um2_h, double k_rho0, double phi_h, double c0, double c_half,
                                  double x0_initial_um) {
  return incompressible_beta1_speed(IncompressibleParams{D_um2_h, k_rho0, phi_h, c0, c_half}, x0_initial_um);
}

}  // namespace colony::validation
