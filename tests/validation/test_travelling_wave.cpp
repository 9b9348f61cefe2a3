// The reference travelling waves (validation/travelling_wave.hpp) against what is known of them
// without them: the beta -> 1 asymptote, a second integration of the untransformed equations,
// the G -> infinity limit of the diffusive wave, the beta = 1 identity v = phi int f, and their
// own tolerance.
#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <stdexcept>
#include <vector>

#include "validation/travelling_wave.hpp"

namespace colony::validation {
namespace {

double monod(double c, double K) { return c / (K + c); }

TEST(CompressibleWaveLimit, PrefactorNearBetaOneIsAnalytic) {
  for (double K : {0.1, 1.0}) {
    const double beta = 0.999;
    const double ratio = compressible_g_limit(beta, K) / std::pow(1 - beta, 0.75);
    const double analytic = 1 / std::sqrt((K + 0.5) * monod(1, K));
    EXPECT_NEAR(compressible_g_prefactor(K), analytic, 1e-15 * analytic);
    EXPECT_NEAR(ratio / analytic, 1, 5e-3) << "K = " << K;
  }
  EXPECT_NEAR(compressible_g_prefactor(0.1), 1.354006, 1e-6);
}

TEST(CompressibleWaveLimit, HalvingTheToleranceMovesGByLessThan1e6) {
  for (double beta : {0.01, 0.3, 0.7, 0.95, 0.999}) {
    const double g = compressible_g_limit(beta, 0.1), g2 = compressible_g_limit(beta, 0.1, 0.5 * kWaveRtol);
    EXPECT_LT(std::fabs(g2 / g - 1), 1e-6) << "beta = " << beta;
  }
}

TEST(CompressibleWaveLimit, GFallsWithBeta) {
  double prev = INFINITY;
  for (double beta = 0.3; beta < 0.995; beta += 0.05) {
    const double g = compressible_g_limit(beta, 0.1);
    EXPECT_LT(g, prev) << "beta = " << beta;
    EXPECT_GT(g, 0);
    prev = g;
  }
}

// The eigenvalue, checked in the equations as stated (x~, c~, p~; no change of variables),
// integrated into the colony (s = -x~) by fixed-step RK4 from the edge series p = Lambda s,
// c = 1 - f(1) s: 1e-6 below Lambda q must reach 0 first, 1e-6 above rho must pass 1 / beta first
// (it still separates them at 1e-7, with h = 1e-3 or 5e-5).
enum class Outcome { QReachesZero, RhoOvershoots, Undecided };
Outcome shoot_untransformed(double lambda, double beta, double K) {
  const auto rho = [](double p) { const double s = std::cbrt(p); return 1 / (1 - s * s); };
  const auto rhs = [&](double c, double p, double& dc, double& dp) {
    dc = -rho(p) * monod(c, K);
    dp = lambda * (rho(p) - (1 - c) / beta);
  };
  const double s0 = 1e-12, h = 2e-4;
  double c = 1 - monod(1, K) * s0, p = lambda * s0;
  for (int i = 0; i < 5'000'000; ++i) {
    double c1, p1, c2, p2, c3, p3, c4, p4;
    rhs(c, p, c1, p1);
    rhs(c + 0.5 * h * c1, p + 0.5 * h * p1, c2, p2);
    rhs(c + 0.5 * h * c2, p + 0.5 * h * p2, c3, p3);
    rhs(c + h * c3, p + h * p3, c4, p4);
    c += h / 6 * (c1 + 2 * c2 + 2 * c3 + c4);
    p += h / 6 * (p1 + 2 * p2 + 2 * p3 + p4);
    if (rho(p) >= 1 / beta) return Outcome::RhoOvershoots;
    if (rho(p) - (1 - c) / beta <= 0) return Outcome::QReachesZero;
  }
  return Outcome::Undecided;
}

TEST(CompressibleWaveLimit, EigenvalueSeparatesTheTwoFatesInTheUntransformedEquations) {
  for (double beta : {0.4, 0.6, 0.8}) {
    const double lambda = compressible_lambda_limit(beta, 0.1);
    EXPECT_EQ(shoot_untransformed(lambda * (1 - 1e-6), beta, 0.1), Outcome::QReachesZero) << "beta = " << beta;
    EXPECT_EQ(shoot_untransformed(lambda * (1 + 1e-6), beta, 0.1), Outcome::RhoOvershoots) << "beta = " << beta;
  }
}

// The diffusive wave is shot the other way (bulk to edge, on the speed): it must tend to the
// D = 0 wave, its gap closing as 1 / G.
TEST(CompressibleWave, TendsToTheLimitAsOneOverG) {
  for (double beta : {0.5, 0.9}) {
    const double gi = compressible_g_limit(beta, 0.1);
    const double gap1 = compressible_g(beta, 0.1, 2e3) / gi - 1, gap2 = compressible_g(beta, 0.1, 2e4) / gi - 1;
    EXPECT_LT(gap1, 0) << "beta = " << beta;
    EXPECT_NEAR(gap1 / gap2, 10, 0.2) << "beta = " << beta;
    EXPECT_LT(std::fabs(gap2), 3e-4) << "beta = " << beta;
  }
}

// beta = 0.01 included: there the bulk's q is a difference of numbers of order 1 / beta = 100.
TEST(CompressibleWave, HalvingTheToleranceMovesGByLessThan1e6) {
  for (double beta : {0.01, 0.5, 0.9}) {
    const double g = compressible_g(beta, 0.1, 200), g2 = compressible_g(beta, 0.1, 200, 0.5 * kWaveRtol);
    EXPECT_LT(std::fabs(g2 / g - 1), 1e-6) << "beta = " << beta;
  }
}

TEST(IncompressibleWave, SpeedIsPhiTimesUptakeAndMRisesWithV) {
  const IncompressibleParams p;
  double prev = -INFINITY;
  for (double v = 25; v < 2000; v *= 1.5) {
    const IncompressibleWave w = incompressible_beta1_wave(p, v);
    EXPECT_NEAR(p.phi * w.uptake / v, 1, 1e-6) << "v = " << v;
    EXPECT_GT(w.conserved(), prev) << "v = " << v;
    EXPECT_GT(w.edge_c, 0);
    EXPECT_LT(w.edge_c, 1);
    prev = w.conserved();
  }
}

TEST(IncompressibleWave, SelectedSpeedCarriesTheInitialM) {
  const IncompressibleParams p;
  const double v = incompressible_beta1_speed(p.D, p.k_rho0, p.phi, p.c0, p.c_half, 20);
  EXPECT_NEAR(incompressible_beta1_wave(p, v).conserved(), 20, 1e-9);
  EXPECT_LT(std::fabs(incompressible_beta1_speed(p, 20, 0.5 * kWaveRtol) / v - 1), 1e-6);
  // Without diffusion M = v c0 (c_half + c0 / 2) / (k rho0): v -> 333.3 um/h as D -> 0.
  IncompressibleParams slow = p;
  slow.D = 0.1;
  EXPECT_NEAR(incompressible_beta1_speed(slow, 20) / (20 * 10 / 0.6), 1, 1e-4);
  EXPECT_GT(v, 20 * 10 / 0.6);
}

TEST(IncompressibleWave, RejectsBetaOtherThanOne) {
  IncompressibleParams p;
  p.k_rho0 = 5;
  EXPECT_THROW(incompressible_beta1_speed(p, 20), std::invalid_argument);
  EXPECT_THROW(compressible_g_limit(1.0, 0.1), std::invalid_argument);
}

}  // namespace
}  // namespace colony::validation
