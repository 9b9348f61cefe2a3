// agents1d: the fully 1D agent model (paper Fig. 3). Rods of diameter d on a line, in order
// (they cannot pass each other), grown from a wall at x = 0 into fresh nutrient.
//
//   neighbours i, i+1 overlap by h = (x_i + l_i/2) - (x_(i+1) - l_(i+1)/2); force E d^(1/2) h^(3/2)
//   the wall at x = 0 pushes the first rod the same way
//   dx_i/dt = F_i / (zeta l_i);  biomass m_i = l_i d, dm_i/dt = phi f(c_i) m_i
//   division at l_div = l_max (1 + sigma xi): two daughters of length l/2, tips where the
//   mother's were (so they touch without overlap)
//
// The nutrient is Field1D over [0, domain_length]; each cell's biomass is deposited on the two
// nearest nodes with the weights that interpolate c_i, the linearised uptake is taken in the
// implicit nutrient step, and each cell grows by (phi / k) x its share of what was taken:
// biomass made = (phi / k) x nutrient used to rounding.
//
// Mechanics: implicit_euler (default) is backward Euler with Newton on the tridiagonal Jacobian
// of the chain, O(N) per iteration and stable for any dt; explicit_euler is the reference. Cells
// behind the active layer that are starved (f(c)/f(c0) < freeze_growth) and still (speed <
// freeze_speed) form a frozen prefix that is not integrated (numerics.freeze).
#pragma once

#include <memory>

#include "engine/core/model.hpp"

namespace colony {

std::unique_ptr<Model> make_agents1d(const RunConfig& c);

}  // namespace colony
