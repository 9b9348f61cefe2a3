// Reference travelling waves of the 1D continuum models, by ODE shooting (no PDE, no engine):
// the numbers the validation report holds the PDE runs against.
//
// Growth is Monod, not normalised: f(c) = c / (c_half + c), so f(c0) = 1 / (1 + K) with
// K = c_half / c0. beta = k rho0 / (phi c0); g(beta) = v / sqrt(E phi f(c0) / (mu rho0)) as in
// P5; G = E / (mu D rho0).
//
// Every solver integrates with Dormand-Prince 5(4) under a relative tolerance `rtol` (max norm
// over the components) and finds its shooting parameter by bisection or Illinois regula falsi
// to well below rtol, so halving rtol moves a result by O(rtol).
#pragma once

namespace colony::validation {

inline constexpr double kWaveRtol = 1e-12;

// ---- Compressible model, p = E (1 - rho0/rho)^(3/2) ----------------------------------------------

// Lambda = mu rho0 v^2 / (E phi beta) of the G -> infinity wave (D = 0): the eigenvalue of
//   dc/dx = rho f(c),   dp/dx = -Lambda (rho - (1 - c) / beta),   rho = 1 / (1 - p^(2/3))
// (c / c0, rho / rho0, p / E, x = xi k rho0 / (v c0)) from the edge (c = 1, p = 0) to the bulk
// (c -> 0, rho -> 1 / beta). beta in (0, 1).
double compressible_lambda_limit(double beta, double K, double rtol = kWaveRtol);

// g(beta) of that wave: g^2 = Lambda beta / f(c0).
double compressible_g_limit(double beta, double K, double rtol = kWaveRtol);

// lim_{beta -> 1} g / (1 - beta)^(3/4) = 1 / sqrt((K + 1/2) f(c0)), analytic (1.354 at K = 0.1):
// near beta = 1 rho ~ 1 and q = rho u / (v rho0) ~ c, so p(bulk) = (1 - beta)^(3/2) =
// Lambda int q dx = Lambda int_0^1 c / f(c) dc = Lambda (K + 1/2).
double compressible_g_prefactor(double K);

// g(beta) at finite G, diffusion kept: the wave shot from the bulk (on its one unstable
// direction) to the edge p = 0, where it must meet the depletion layer ahead,
// c = c0 - A exp(-v xi / D). Below compressible_g_limit by ~0.12 / (G (1 - beta)^(3/2)) relative
// once that is small (so the limit needs G (1 - beta)^(3/2) >> 1). Cost ~ G: G <= 1e6 is seconds.
double compressible_g(double beta, double K, double G, double rtol = kWaveRtol);

// ---- Incompressible model at beta = 1 -----------------------------------------------------------

// Every v is a travelling wave at beta = 1; these are the wave's integrals at one v.
struct IncompressibleWave {
  double speed;          // v, um/h
  double edge_c;         // c at the front, c0 units
  double nutrient_in;    // int_{-inf}^0 c dxi behind the front, c um
  double deficit_ahead;  // int_0^inf (c0 - c) dxi = (c0 - c(0)) D / v, c um
  double uptake;         // int_{-inf}^0 f(c) dxi, um: v = phi x uptake is the wave's own check
  double conserved() const { return nutrient_in - deficit_ahead; }  // M, c um
};

struct IncompressibleParams {
  double D = 100;       // um^2/h
  double k_rho0 = 10;   // uptake rate of the packed colony, c/h; beta = 1 needs k rho0 = phi c0
  double phi = 10;      // 1/h
  double c0 = 1;
  double c_half = 0.1;
};

// The wave of speed v (um/h): behind the front D c'' + v c' = k rho0 f(c) with c -> 0 deep inside,
// shot from the linear tail c ~ exp(sigma xi) up to where c' meets the layer ahead,
// D c'(0) = v (c0 - c(0)) (continuity of c and c').
IncompressibleWave incompressible_beta1_wave(const IncompressibleParams& p, double v, double rtol = kWaveRtol);

// The speed the run selects: at beta = 1 M = int_0^L (c - c0) dx + c0 x0 is conserved (one unit
// of nutrient makes phi / k of biomass; only the reservoir at x = L supplies any), so from c = c0
// everywhere at t = 0 the wave has M(v) = c0 x0(0). M rises with v. Throws std::invalid_argument
// unless k_rho0 = phi c0. The defaults with x0(0) = 20 um (P1): 337.096 um/h (333.3 as D -> 0).
double incompressible_beta1_speed(const IncompressibleParams& p, double x0_initial_um, double rtol = kWaveRtol);
double incompressible_beta1_speed(double D_um2_h, double k_rho0, double phi_h, double c0, double c_half,
                                  double x0_initial_um);

}  // namespace colony::validation
