// The continuum models of the paper, in 1D, on [0, L] with the colony growing from x = 0.
//
// continuum1d-incompressible, Eqs. (1)-(2):
//   c_t = D c_xx - k rho0 f(c) H(x0 - x),   dx0/dt = phi int_0^x0 f(c) dx.
// The front x0 is a real number: the node it cuts takes the uptake of the covered fraction of
// its cell, and x0 advances by (phi / (k rho0)) x the uptake actually taken, so biomass made =
// (phi / k) x nutrient used exactly, and x0 moves continuously through the grid.
//
// continuum1d-compressible, Eqs. (6)-(8) with p = E (1 - rho0/rho)^(3/2) (0 for rho <= rho0):
//   c_t = D c_xx - k rho f(c),  rho_t + (rho v)_x = phi rho f(c),  p_x = -mu rho v.
// With mu constant the flux is rho v = -p_x / mu: a degenerate nonlinear diffusion of rho,
// stiff (rate ~ p'(rho) / (mu h^2)) and with a sharp edge where p vanishes. Finite volumes with
// face fluxes -(p_(i+1) - p_i) / (mu h) (conservative, no flux at both ends), backward Euler,
// Newton on the tridiagonal Jacobian: stable for any G = E / (mu D rho0); the growth source is
// (phi / k) x the uptake the nutrient step took (exact biomass balance). mu rho0 = zeta / d.
//
// Both: first order in dt (backward Euler, operator split nutrient -> biomass), second order in
// h in the smooth parts, first order at the front. The run stops cleanly when the front comes
// within numerics.domain_margin of x = L (stated in the message).
#pragma once

#include <memory>

#include "engine/core/model.hpp"

namespace colony {

std::unique_ptr<Model> make_continuum_incompressible(const RunConfig& c);
std::unique_ptr<Model> make_continuum_compressible(const RunConfig& c);

// p(rho) and dp/drho of the compressible model.
double hertz_pressure(double rho, double rho0, double E);
double hertz_pressure_slope(double rho, double rho0, double E);

}  // namespace colony
