// Growth, nutrient uptake and division of cells.
//
// Growth is dm/dt = phi f(c) m and uptake k f(c) m (Monod f). Per step each mobile cell asks the
// nutrient grid for (k / phi) m_i (exp(phi f(c_i) dt) - 1), exact for c held over the step, and
// grows by (phi / k) times what it was granted, so the
// biomass made equals (phi / k) x nutrient used to rounding, even when a grid cell runs dry.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/nutrient/nutrient_field.hpp"

namespace colony {

struct GrowthStep {
  double biomass_made = 0;    // um^2
  double nutrient_taken = 0;  // c um^2
  double growth_rate_sum = 0; // sum of f(c_i) m_i over mobile cells, um^2 (active-layer measure)
  double max_tip_growth = 0;  // largest tip extension, (l_new - l_old) / 2, um
};

class Growth {
 public:
  // Samples c at every mobile cell (into `c_at_cell`, by cell index; the entries of cells
  // frozen at the call are left as they were, stale), takes the uptake from the field and
  // grows the mobile cells over dt (h).
  // `mobile`: the indices of the cells with frozen == 0, ascending (a starved, frozen interior
  // is most of a large colony, and the loops skip it); null: every cell is checked.
  GrowthStep grow(Cells& cells, NutrientField& field, const PhysicsParams& p, double dt,
                  const std::vector<std::uint32_t>* mobile = nullptr);

  // Divides every mobile cell whose length reached its division length, in index order.
  // Daughter A keeps the index, daughter B is appended (and to `mobile`, which stays
  // ascending); both get fresh ids. Returns (index A, index B) per division.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> divide(Cells& cells, const PhysicsParams& p,
                                                             std::uint64_t seed,
                                                             std::int64_t& next_id,
                                                             std::vector<std::uint32_t>* mobile = nullptr);

  const std::vector<double>& c_at_cell() const { return c_; }  // valid for the mobile cells

 private:
  std::vector<NutrientField::Stencil> stencils_;
  std::vector<double> c_, demand_, granted_, block_;
  std::vector<std::uint32_t> all_;  // the unfrozen cells, when no mobile list is given
};

// Division length of a newborn cell with this id: l_max (1 + sigma xi), xi ~ U[-1, 1].
double division_length(const PhysicsParams& p, std::uint64_t seed, std::int64_t id);

}  // namespace colony
