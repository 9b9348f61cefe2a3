// The stiff-stable mechanics: RKC2 coefficients, the Gauss-Newton contact operator and its
// CG solve, the explicit blow-up against rkc2 and ros2 at 100x that step, and convergence with
// the tolerance against a converged explicit reference.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>

#include "api/run_spec.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/mechanics/stiff.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

using nlohmann::json;
using test::config_for;

// RKC2 (or RKC1, whose gt_j are 0) applied to y' = lambda y (y0 = 1) with z = dt lambda: the
// amplification factor.
double rkc2_amplification(const RkcCoefficients& c, double z) {
  const double F0 = z;  // dt F(y0)
  double ya = 0, yb = c.mut[1] * F0;
  for (int j = 2; j <= c.stages; ++j) {
    const double yc = c.mu[j] * yb + c.nu[j] * ya + c.mut[j] * z * (1 + yb) + c.gt[j] * F0;
    ya = yb;
    yb = yc;
  }
  return 1 + yb;
}

TEST(Rkc2, StableOnTheWholeIntervalAndSecondOrder) {
  for (int s : {2, 3, 5, 10, 40, 200}) {
    const RkcCoefficients c = rkc2_coefficients(s);
    EXPECT_GT(c.stability_bound, 0.6 * (s * s - 1)) << s;
    EXPECT_LT(c.stability_bound, 0.67 * s * s) << s;
    for (int k = 0; k <= 2000; ++k) {
      const double z = -c.stability_bound * k / 2000.0;
      ASSERT_LE(std::fabs(rkc2_amplification(c, z)), 1.0 + 1e-9) << "s = " << s << ", z = " << z;
    }
    // Local error ~ z^3: halving z divides it by ~8.
    const double e1 = std::fabs(rkc2_amplification(c, -0.02) - std::exp(-0.02));
    const double e2 = std::fabs(rkc2_amplification(c, -0.01) - std::exp(-0.01));
    EXPECT_NEAR(std::log2(e1 / e2), 3.0, 0.2) << s;
  }
}

TEST(Rkc2, FewestStagesThatCoverTheStep) {
  for (double eps : {kRkcDampingSommeijer, 0.5, 2.0, 4.0})
    for (double dt_rho : {0.1, 1.0, 5.0, 37.0, 1000.0, 1e5}) {
      const int s = rkc2_stages(dt_rho, eps);
      EXPECT_GE(rkc2_coefficients(s, eps).stability_bound, dt_rho) << eps;
      if (s > 2) { EXPECT_LT(rkc2_coefficients(s - 1, eps).stability_bound, dt_rho) << eps; }
    }
}

// numerics.rkc_damping: any damping keeps the method stable on its interval and second order;
// more damping shrinks the stiff modes' amplification away from z = 0 (the figures the spec field
// quotes, at s = 15) and costs some interval per stage.
TEST(Rkc2, DampingTradesIntervalForHowHardStiffModesDecay) {
  struct Row { double eps, stiff_max, per_s2; };
  const Row rows[] = {{kRkcDampingSommeijer, 0.951, 0.650}, {0.5, 0.856, 0.623}, {1.0, 0.747, 0.589}};
  double last_bound = 1e300, last_stiff = 1;
  for (const Row& r : rows) {
    const int s = 15;
    const RkcCoefficients c = rkc2_coefficients(s, r.eps);
    EXPECT_NEAR(c.stability_bound / (s * s), r.per_s2, 0.001) << r.eps;
    EXPECT_LT(c.stability_bound, last_bound);
    last_bound = c.stability_bound;
    double stiff = 0;
    for (int k = 0; k <= 4000; ++k) {
      const double z = -5.0 - (c.stability_bound - 5.0) * k / 4000.0;
      const double R = rkc2_amplification(c, z);
      ASSERT_LE(std::fabs(R), 1.0) << "eps = " << r.eps << ", z = " << z;
      stiff = std::max(stiff, std::fabs(R));
    }
    EXPECT_NEAR(stiff, r.stiff_max, 0.002) << r.eps;
    EXPECT_LT(stiff, last_stiff);
    last_stiff = stiff;
    const double e1 = std::fabs(rkc2_amplification(c, -0.02) - std::exp(-0.02));
    const double e2 = std::fabs(rkc2_amplification(c, -0.01) - std::exp(-0.01));
    EXPECT_NEAR(std::log2(e1 / e2), 3.0, 0.2) << r.eps;
  }
}

// RKC1: stable on its whole interval, about three times RKC2's per stage, first order, and its
// error factor is the local error's constant: R(z) - exp(z) ~ -error_factor z^2.
TEST(Rkc1, StableOnTheWholeIntervalAndFirstOrder) {
  for (double eps : {0.05, kRkc1Damping, 0.5})
    for (int s : {2, 3, 5, 10, 40, 200}) {
      const RkcCoefficients c = rkc1_coefficients(s, eps);
      EXPECT_EQ(c.order, 1);
      if (eps <= kRkc1Damping) {  // (2 - 4 eps / 3) s^2 is the small-eps form (Verwer 1996); 1.14x it at 0.5
        const double approx = (2.0 - 4.0 * eps / 3.0) * s * s;
        EXPECT_NEAR(c.stability_bound / approx, 1.0, s < 5 ? 0.1 : 0.02) << "s = " << s << ", eps = " << eps;
        EXPECT_GT(c.stability_bound, 2.8 * rkc2_coefficients(s, 0.5).stability_bound) << s;
      }
      for (int k = 0; k <= 2000; ++k) {
        const double z = -c.stability_bound * k / 2000.0;
        ASSERT_LE(std::fabs(rkc2_amplification(c, z)), 1.0 + 1e-9) << "s = " << s << ", z = " << z;
      }
      const double e1 = rkc2_amplification(c, -0.02) - std::exp(-0.02);
      const double e2 = rkc2_amplification(c, -0.01) - std::exp(-0.01);
      EXPECT_NEAR(std::log2(std::fabs(e1 / e2)), 2.0, 0.05) << s;
      EXPECT_NEAR(-e2 / (0.01 * 0.01), c.error_factor, 0.02 * c.error_factor) << s;
    }
  // eps = kRkc1Damping damps the stiff modes as hard as rkc2's default damping 0.5 does (s = 15,
  // z < -5: 0.856 for rkc2), the reason for that default.
  const RkcCoefficients c = rkc1_coefficients(15);
  double stiff = 0;
  for (int k = 0; k <= 4000; ++k)
    stiff = std::max(stiff, std::fabs(rkc2_amplification(c, -5.0 - (c.stability_bound - 5.0) * k / 4000.0)));
  EXPECT_NEAR(stiff, 0.86, 0.01);
  for (double dt_rho : {0.1, 1.0, 5.0, 37.0, 1000.0, 1e5}) {
    const int s = rkc1_stages(dt_rho);
    EXPECT_GE(rkc1_coefficients(s).stability_bound, dt_rho);
    if (s > 2) { EXPECT_LT(rkc1_coefficients(s - 1).stability_bound, dt_rho); }
  }
}

// Plain loops: Eigen's AVX-512 reductions trip a false -Wmaybe-uninitialized in GCC 12.
double dot(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  double s = 0;
  for (Eigen::Index k = 0; k < a.size(); ++k) s += a[k] * b[k];
  return s;
}
double norm(const Eigen::VectorXd& a) { return std::sqrt(dot(a, a)); }

// A few overlapping rods, by hand.
Cells cluster() {
  Cells c;
  auto add = [&](double x, double y, double ang, double l) {
    c.add(x, y, std::cos(ang), std::sin(ang), l, rod_area(l, 1.0), 4.0, static_cast<std::int64_t>(c.size()));
  };
  add(0, 0, 0, 3);
  add(0.4, 0.85, 0.1, 2.5);
  add(-1.6, 0.5, 1.2, 3.2);
  add(1.9, -0.4, -0.7, 2.2);
  add(0.2, -0.9, 0.05, 3.0);
  return c;
}

TEST(ContactOperator, SymmetricPositiveDefiniteAndCgSolves) {
  Cells c = cluster();
  NeighbourList list;
  list.build(c, 0, 1.0, 0.3);
  HertzContacts hc;
  hc.keep_jacobian = true;
  hc.compute(c, list, 0, 4e6, 1.0, Wall{});
  ContactOperator A;
  A.capture(c, list, hc, 200);
  A.set_scale(1e-3, 0.0);
  const Eigen::Index n = 3 * static_cast<Eigen::Index>(c.size());
  Eigen::VectorXd u(n), v(n);
  for (Eigen::Index k = 0; k < n; ++k) { u[k] = std::sin(0.7 * k - 1); v[k] = std::cos(0.3 * k); }
  Eigen::VectorXd Au, Av;
  A.apply(u, Au);
  A.apply(v, Av);
  EXPECT_NEAR(dot(u, Av), dot(v, Au), 1e-12 * std::fabs(dot(u, Av)));
  EXPECT_GT(dot(u, Au), 0);
  // The contact part is not negligible here (else the test shows nothing).
  EXPECT_GT(norm(Au - A.friction().cwiseProduct(u)), 10 * norm(A.friction().cwiseProduct(u)));
  Eigen::VectorXd x;
  const CgResult r = conjugate_gradients(A, v, x, 1e-10, 200);
  ASSERT_TRUE(r.converged);
  Eigen::VectorXd Ax;
  A.apply(x, Ax);
  EXPECT_LE(norm(Ax - v), 1e-9 * norm(v));
}

TEST(ContactOperator, FloorGoesToPairsNearContactOnly) {
  // Three rods in a row along y, none touching: 0 pushed onto 1 by a fourth rod pressing it
  // from below (so 0 has a start velocity towards 1), 1 and 2 apart by 0.5 d and at rest.
  // The floor (reach 0.1 d plus 10 dt x closing speed) must go to the pair 0-1 once dt is long
  // enough for 0 to close its gap, to the touching pair 3-0 always, and never to 1-2.
  Cells c;
  c.add(0, 0, 1, 0, 3, rod_area(3, 1), 4, 0);
  c.add(0, 1.3, 1, 0, 3, rod_area(3, 1), 4, 1);    // gap 0.3 d above 0
  c.add(0, 2.8, 1, 0, 3, rod_area(3, 1), 4, 2);    // gap 0.5 d above 1
  c.add(0, -0.8, 1, 0, 3, rod_area(3, 1), 4, 3);   // overlaps 0 by 0.2 d
  c.frozen[3] = 1;                                   // held: it pushes 0 up
  NeighbourList list;
  list.build(c, 0, 1.0, 1.0);
  HertzContacts hc;
  hc.keep_jacobian = true;
  hc.compute(c, list, 0, 4e6, 1.0, Wall{});
  ASSERT_GT(hc.fy[0], 0);
  const double k_floor = 1e5;
  // Coupling between two cells through K along y: (A e_y(a))_y(b), with c = 1.
  auto coupling = [&](ContactOperator& A, int a, int b) {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(12), Av;
    v[3 * a + 1] = 1;
    A.apply(v, Av);
    return Av[3 * b + 1];
  };
  ContactOperator A;
  A.capture(c, list, hc, 200, k_floor, 0.1);
  const double v0 = hc.fy[0] / (200 * 3.0);  // 0's start speed towards 1, um/h
  A.set_scale(1.0, 0.0);  // no step: only the reach counts
  EXPECT_GT(coupling(A, 0, 0), 1.01 * A.friction()[1]) << "the touching pair 3-0 stiffens 0's own row";
  EXPECT_EQ(coupling(A, 0, 1), 0.0) << "gap 0.3 d is outside the 0.1 d reach";
  EXPECT_EQ(coupling(A, 1, 2), 0.0);
  A.set_scale(1.0, 0.2 / (10 * v0) * 1.01);  // 0.1 d + 10 dt v0 just past the 0.3 d gap
  EXPECT_LT(coupling(A, 0, 1), 0.0) << "0 closes on 1 within the step: floored";
  EXPECT_EQ(coupling(A, 1, 2), 0.0) << "1 and 2 do not approach each other";
  A.set_scale(1.0, 0.2 / (10 * v0) * 0.99);  // 0.1 d + 10 dt v0 just short of it
  EXPECT_EQ(coupling(A, 0, 1), 0.0);
}

TEST(ContactOperator, MatchesTheForceDerivativeWhereTheNormalIsFixed) {
  // Two parallel rods pressed side by side: moving one across keeps the normal, so the
  // Gauss-Newton Hessian is the exact derivative of the force.
  Cells c;
  c.add(0, 0, 1, 0, 3, rod_area(3, 1), 4, 0);
  c.add(0.3, 0.9, 1, 0, 3, rod_area(3, 1), 4, 1);
  NeighbourList list;
  list.build(c, 0, 1.0, 0.3);
  HertzContacts hc;
  hc.keep_jacobian = true;
  hc.compute(c, list, 0, 4e6, 1.0, Wall{});
  const double fy0 = hc.fy[1];
  ContactOperator A;
  A.capture(c, list, hc, 200);
  A.set_scale(1.0, 0.0);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(6), Av;
  v[4] = 1;  // cell 1, y
  A.apply(v, Av);
  const double eps = 1e-7;
  c.y[1] += eps;
  hc.compute(c, list, 0, 4e6, 1.0, Wall{});
  const double dfy = (hc.fy[1] - fy0) / eps;
  EXPECT_NEAR(Av[4] - A.friction()[4], -dfy, 1e-5 * std::fabs(dfy));
  EXPECT_NEAR(Av[1], dfy, 1e-5 * std::fabs(dfy));  // reaction on cell 0
}

TEST(ContactOperator, CgSolveIsBitIdenticalWithOneOrTwoThreads) {
  // A lattice of 80 x 80 overlapping, slightly turned rods: large enough that every loop of the
  // operator, the preconditioner and the block sums runs in parallel.
  Cells c;
  for (int iy = 0; iy < 80; ++iy)
    for (int ix = 0; ix < 80; ++ix) {
      const double ang = 0.05 * std::sin(0.37 * ix + 0.11 * iy);
      c.add(2.9 * ix + 0.2 * std::sin(iy), 0.93 * iy, std::cos(ang), std::sin(ang), 3.0, rod_area(3, 1), 4,
            static_cast<std::int64_t>(c.size()));
    }
  NeighbourList list;
  list.build(c, 0, 1.0, 0.3);
  HertzContacts hc;
  hc.keep_jacobian = true;
  hc.compute(c, list, 0, 4e6, 1.0, Wall{});
  ASSERT_GT(list.pairs(), 8192u);
  Eigen::VectorXd b(3 * static_cast<Eigen::Index>(c.size()));
  for (std::size_t i = 0; i < c.size(); ++i) { b[3 * i] = hc.fx[i]; b[3 * i + 1] = hc.fy[i]; b[3 * i + 2] = hc.torque[i]; }
  auto solve = [&](int threads) {
    omp_set_num_threads(threads);
    ContactOperator A;
    A.capture(c, list, hc, 200, 1e4);
    A.set_scale(1e-3, 0.0);
    Eigen::VectorXd x;
    const CgResult r = conjugate_gradients(A, b, x, 1e-8, 1000);
    EXPECT_TRUE(r.converged);
    return x;
  };
  const Eigen::VectorXd one = solve(1), two = solve(2);
  omp_set_num_threads(2);
  for (Eigen::Index k = 0; k < one.size(); ++k) ASSERT_EQ(one[k], two[k]) << k;
}

// A strip colony grown for 0.3 h (dense, pushed by growth against its frozen backing), once.
const Simulation& grown_strip() {
  static const Simulation sim = [] {
    Simulation s(config_for("strip2d", {{"numerics", {{"integrator", "adaptive_euler"}}}}));
    EXPECT_TRUE(s.advance_to(0.3)) << s.message();
    return s;
  }();
  return sim;
}

// The grown strip continued with other numerics.
std::unique_ptr<Simulation> from_strip(const json& numerics) {
  auto sim = std::make_unique<Simulation>(grown_strip());
  json spec = {{"scene", "strip2d"}, {"params", {{"width", 30}}}, {"numerics", numerics}};
  sim->set_numerics(api::resolve_spec(spec).config.numerics);
  return sim;
}

// Relaxation only: the grown strip without growth (its nutrient emptied).
std::unique_ptr<Simulation> relax(const json& numerics) {
  auto sim = from_strip(numerics);
  Numerics n = sim->config().numerics;
  n.growth_dt = n.nutrient_dt = 1e9;  // no growth update inside the window
  sim->set_numerics(n);
  return sim;
}

double explicit_safe_step() {
  // 2 / lambda_est, lambda_est = 4 max sum(dF/dh) / (zeta l): below the true limit (MODEL_NOTES).
  auto sim = from_strip({{"integrator", "explicit_euler"}, {"dt", 1e-9}});
  double dt = 0;
  EXPECT_TRUE(sim->mechanics_step(dt));
  double lmax = 0;
  const Cells& c = sim->cells();
  for (std::size_t i = 0; i < c.size(); ++i)
    lmax = std::max(lmax, 4 * sim->contacts().stiffness[i] / (200 * c.length[i]));
  return 2 / lmax;
}

// Position error (um) against `ref` by cell id: the largest, and the RMS (the norm
// numerics.tolerance bounds).
struct PositionError {
  double max = 0, rms = 0;
};
PositionError position_errors(const Simulation& sa, const Simulation& sref) {
  const Cells& a = sa.cells();
  const Cells& ref = sref.cells();
  const double period_x = sref.scene().period_x();  // a cell that crossed the seam is not off by W
  std::map<std::int64_t, std::size_t> at;
  for (std::size_t i = 0; i < ref.size(); ++i) at[ref.id[i]] = i;
  PositionError e;
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::size_t j = at.at(a.id[i]);
    double dx = a.x[i] - ref.x[j];
    if (period_x > 0) dx -= period_x * std::nearbyint(dx / period_x);
    const double d = std::hypot(dx, a.y[i] - ref.y[j]);
    e.max = std::max(e.max, d);
    s += d * d;
  }
  e.rms = std::sqrt(s / static_cast<double>(a.size()));
  return e;
}
double position_error(const Simulation& a, const Simulation& ref) { return position_errors(a, ref).max; }

TEST(StiffMechanics, ExplicitEulerBlowsUpWhereRkc2Rkc1AndRos2AreStableAt100xThatStep) {
  // The grown strip relaxing (no growth in the window): explicit Euler's limit found by
  // bisection; rkc2, rkc1 and ros2 each hold 100x the blow-up step. (With a 5 um skin rkc2 at 100x
  // took 3 of 12 steps at full size: its inner stages passed half the skin, so the list was
  // rebuilt and the step halved. That is list cost, not stability; hence the 20 um skin.)
  const double safe = explicit_safe_step();
  // The explicit limit, by bisection on dt: unstable = the run ends Unstable within 400 steps.
  auto blows_up = [&](double dt) {
    auto sim = relax({{"integrator", "explicit_euler"}, {"dt", dt}});
    return !sim->advance_to(sim->time() + 400 * dt);
  };
  ASSERT_FALSE(blows_up(safe)) << "explicit Euler at 2 / lambda_est = " << safe << " h";
  double lo = safe, hi = 2 * safe;
  while (!blows_up(hi)) { lo = hi; hi *= 2; ASSERT_LT(hi, 100 * safe); }
  while (hi > 1.05 * lo) {
    const double mid = std::sqrt(lo * hi);
    (blows_up(mid) ? hi : lo) = mid;
  }
  const double bad = hi;
  std::printf("explicit Euler: 2 / lambda_est = %.3g h, stable at %.3g h, blown up at %.3g h\n", safe, lo, hi);
  {
    // rkc2 sizes its stages for 1.2 x the radius it measures by power iteration, between what
    // explicit Euler's blow-up shows (2 / hi: the blow-up needs a linearly unstable mode; it
    // comes at a larger step than the linear radius says, as the Hertz force saturates where an
    // oscillating pair parts) and the per-cell estimate (an upper bound), and below the
    // estimate / 1.2 that sized the stages before.
    auto sim = relax({{"integrator", "rkc2"}});
    ASSERT_TRUE(sim->step()) << sim->message();
    const double measured = sim->measured_radius_ratio() * sim->spectral_radius_estimate();
    std::printf("rkc2: per-cell estimate %.3g /h, measured %.3g /h, explicit Euler's blow-up 2 / dt = %.3g-%.3g /h\n",
                sim->spectral_radius_estimate(), measured, 2 / hi, 2 / lo);
    EXPECT_GT(measured, 2 / hi);
    EXPECT_LE(measured, sim->spectral_radius_estimate());
    EXPECT_LT(sim->measured_radius_ratio(), 1 / 1.2);
  }
  const double T = 500 * bad;
  auto ref = relax({{"integrator", "explicit_euler"}, {"dt", 0.1 * safe}});
  const double t0 = ref->time();
  ASSERT_TRUE(ref->advance_to(t0 + T)) << ref->message();
  // The error test off (a tolerance the run spec would not take) so that every step is the
  // full 100x step; a skin that keeps the list valid over it (set below). Stability is tested here; what
  // such a step costs in accuracy is docs/NUMERICS.md's work-precision chart.
  const double factor = 100;
  for (const char* m : {"rkc2", "rkc1", "ros2"}) {
    const double big = factor * bad;
    auto sim = relax({{"integrator", m}, {"dt", big}, {"dt_max", big}, {"skin", 5.0}, {"cg_max_iterations", 5000}});
    Numerics n = sim->config().numerics;
    n.tolerance = 1e9;
    n.skin = 20.0;  // past the run spec's bound (5 um), as the tolerance is
    sim->set_numerics(n);
    double dt = 0;
    ASSERT_TRUE(sim->mechanics_step(dt));  // the start: overlaps before any step
    const double h0 = sim->contact_stats().max_overlap;
    sim->set_numerics(n);
    const std::int64_t steps0 = sim->steps();
    std::int64_t full = 0;
    while (sim->time() < (t0 + T) * (1 - 1e-12)) {
      ASSERT_TRUE(sim->step()) << m << ": " << sim->message();
      full += sim->last_dt() >= big * (1 - 1e-12) ? 1 : 0;
    }
    EXPECT_GE(full, sim->steps() - steps0 - 1) << m << ": every step but the last was the full 100x step";
    for (double x : sim->cells().x) ASSERT_TRUE(std::isfinite(x));
    EXPECT_LT(sim->contact_stats().max_overlap, h0) << m << ": the packing relaxed";
    const double err = position_error(*sim, *ref);
    std::printf("%s: dt = %g x %.3g h, full steps %lld of %lld, max overlap %.3f -> %.3f (reference %.3f), largest position error %.3g um\n", m,
                factor, bad, static_cast<long long>(full), static_cast<long long>(sim->steps() - steps0), h0, sim->contact_stats().max_overlap, ref->contact_stats().max_overlap, err);
  }
}

TEST(StiffMechanics, Ros2DoesNotDependOnTheSkin) {
  // The skin is a cost parameter. ros2's K gives a stiffness floor to pairs near contact; when
  // that floor went to every listed pair, the 5 um skin's run relaxed slower and ended 0.28 um
  // from the reference where the 1 um skin's ended 0.03 um from it.
  const double dt = 2 * explicit_safe_step();
  std::vector<std::unique_ptr<Simulation>> runs;
  for (double skin : {1.0, 5.0}) {
    auto sim = relax({{"integrator", "ros2"}, {"dt", dt}, {"dt_max", dt}, {"skin", skin}});
    Numerics n = sim->config().numerics;
    n.tolerance = 1e9;  // fixed steps: the same step sequence for both skins
    sim->set_numerics(n);
    for (int k = 0; k < 100; ++k) ASSERT_TRUE(sim->step()) << "skin " << skin << ": " << sim->message();
    runs.push_back(std::move(sim));
  }
  const PositionError e = position_errors(*runs[0], *runs[1]);
  std::printf("ros2 at skins 1 and 5 um: largest difference %.3g um, RMS %.3g um\n", e.max, e.rms);
  EXPECT_LT(e.max, 1e-6);
}

TEST(StiffMechanics, ErrorFallsWithTheToleranceTowardsTheExplicitReference) {
  const double T = 2e-3;  // h: many relaxation times of a contact
  const double safe = explicit_safe_step();
  auto ref = relax({{"integrator", "explicit_euler"}, {"dt", 0.02 * safe}});
  ASSERT_TRUE(ref->advance_to(ref->time() + T)) << ref->message();
  // The reference's own error: first order, so halving its step halves it.
  auto ref2 = relax({{"integrator", "explicit_euler"}, {"dt", 0.04 * safe}});
  ASSERT_TRUE(ref2->advance_to(ref2->time() + T)) << ref2->message();
  const double ref_err = position_error(*ref2, *ref);
  std::printf("reference error ~ %.3g um\n", ref_err);
  ASSERT_LT(ref_err, 5e-4);
  for (const char* m : {"rkc2", "rkc1", "ros2"}) {
    std::vector<double> err;
    for (double tol : {1e-2, 1e-3, 1e-4}) {
      auto sim = relax({{"integrator", m}, {"tolerance", tol}, {"dt_max", T}, {"skin", 0.3}});  // the reference's skin: same pair order
      const double t_end = sim->time() + T;
      ASSERT_TRUE(sim->advance_to(t_end)) << m << ": " << sim->message();
      // The last step is cut to land on t_end: without that, an adaptive step passed it by up
      // to a step, and the "error" at tolerance 1e-4 was the colony's drift over the overshoot
      // (0.004 um RMS, more than at 1e-3).
      ASSERT_EQ(sim->time(), t_end) << m;
      const PositionError e = position_errors(*sim, *ref);
      err.push_back(e.max);
      std::printf("%s tol %g: largest position error %.3g um, RMS %.3g um\n", m, tol, e.max, e.rms);
    }
    // The tolerance bounds the RMS local error; the largest error of one cell falls with it
    // (rkc2: 2.1e-3, 2.7e-4, 1.3e-4 um). ros2's estimate is first order and filtered through
    // (Z + gamma dt K)^-1, so its error falls more slowly with the tolerance (0.021, 0.012,
    // 4.5e-3 um; docs/NUMERICS.md's work-precision chart shows the same). rkc1 is first order:
    // its step grows as the tolerance to the 1/2, not the 1/3 (6.3e-3, 2.1e-3, 8.6e-4 um).
    const std::string name = m;
    EXPECT_LT(err[1], err[0]) << m;
    EXPECT_LT(err[2], err[1]) << m;
    EXPECT_LT(err[2], (name == "rkc2" ? 0.1 : name == "rkc1" ? 0.2 : 0.3) * err[0]) << m;
    EXPECT_LT(err[2], name == "rkc2" ? 1e-3 : name == "rkc1" ? 2e-3 : 1e-2) << m << ": near the reference at tolerance 1e-4 um";
  }
}

}  // namespace
}  // namespace colony

namespace colony {
namespace {

TEST(StiffMechanics, ATolerancePastReachEndsTheRunWithTheReason) {
  for (const char* m : {"rkc2", "rkc1", "ros2"}) {
    // Below rounding: no step, however short, meets it (a merely tiny tolerance is met by a tiny step).
    auto sim = from_strip({{"integrator", m}, {"tolerance", 1e-30}});
    EXPECT_FALSE(sim->advance_to(sim->time() + 0.01)) << m;
    EXPECT_EQ(sim->status(), RunStatus::Unstable) << m;
    EXPECT_NE(sim->message().find(std::string(m) + " cannot meet numerics.tolerance = 1e-30 um"), std::string::npos)
        << sim->message();
    EXPECT_NE(sim->message().find("the error estimate exceeded numerics.tolerance"), std::string::npos) << sim->message();
    for (double x : sim->cells().x) ASSERT_TRUE(std::isfinite(x));
  }
}

}  // namespace
}  // namespace colony
