#include "engine/agents2d/growth.hpp"
#include "engine/core/parallel.hpp"

#include <cmath>

#include "engine/core/rng.hpp"

namespace colony {

double division_length(const PhysicsParams& p, std::uint64_t seed, std::int64_t id) {
  const double xi = random_symmetric(seed, RngStream::DivisionLength, static_cast<std::uint64_t>(id));
  return p.l_max() * (1.0 + p.division_noise * xi);
}

GrowthStep Growth::grow(Cells& c, NutrientField& field, const PhysicsParams& p, double dt,
                        const std::vector<std::uint32_t>* mobile) {
  const std::size_t n = c.size();
  if (!mobile) {
    all_.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (!c.frozen[i]) all_.push_back(static_cast<std::uint32_t>(i));
    mobile = &all_;
  }
  const std::vector<std::uint32_t>& at = *mobile;
  const std::size_t m = at.size();
  stencils_.resize(m);
  demand_.resize(m);
  c_.resize(n);
#pragma omp parallel for schedule(static) if (m >= kParallelMinItems)
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = at[k];
    stencils_[k] = field.cell_stencil(c.x[i], c.y[i], c.ux[i], c.uy[i], c.length[i]);
    c_[i] = field.sample(stencils_[k]);
    // Exact for c held over the interval: m grows by m (exp(phi f dt) - 1), which takes
    // (k / phi) times that of nutrient; forward Euler (phi f m dt) was 5% short at phi dt = 0.1.
    demand_[k] = (p.k / p.phi) * c.mass[i] * std::expm1(p.phi * p.monod(c_[i]) * dt);
  }
  field.take_uptake(stencils_, demand_, granted_);
  const double yield = p.phi / p.k;  // biomass per unit nutrient
  const double d = p.diameter;
  // Sums over fixed blocks of cell indices, so that they do not depend on the thread count
  // (nor on which cells are frozen: a frozen cell adds nothing to its block).
  constexpr std::size_t kBlock = 2048;
  const std::size_t nb = (n + kBlock - 1) / kBlock;
  block_.assign(4 * nb, 0.0);
  std::vector<std::size_t> first(nb + 1, m);  // block b: at[first[b] .. first[b + 1])
  for (std::size_t b = 0, k = 0; b < nb; ++b) {
    while (k < m && at[k] < b * kBlock) ++k;
    first[b] = k;
  }
#pragma omp parallel for schedule(static) if (m >= kParallelMinItems)
  for (std::size_t b = 0; b < nb; ++b) {
    double made = 0, taken = 0, rate = 0, dmax = 0;
    for (std::size_t k = first[b]; k < first[b + 1]; ++k) {
      const std::size_t i = at[k];
      const double dm = yield * granted_[k];
      c.mass[i] += dm;
      const double l = rod_length_from_area(c.mass[i], d);
      dmax = std::max(dmax, 0.5 * (l - c.length[i]));  // each end point moves out by half
      c.length[i] = l;
      made += dm;
      taken += granted_[k];
      rate += p.monod(c_[i]) * c.mass[i];
    }
    block_[4 * b] = made; block_[4 * b + 1] = taken; block_[4 * b + 2] = rate; block_[4 * b + 3] = dmax;
  }
  GrowthStep out;
  for (std::size_t b = 0; b < nb; ++b) {
    out.biomass_made += block_[4 * b];
    out.nutrient_taken += block_[4 * b + 1];
    out.growth_rate_sum += block_[4 * b + 2];
    out.max_tip_growth = std::max(out.max_tip_growth, block_[4 * b + 3]);
  }
  return out;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> Growth::divide(Cells& c, const PhysicsParams& p,
                                                                   std::uint64_t seed,
                                                                   std::int64_t& next_id,
                                                                   std::vector<std::uint32_t>* mobile) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
  const std::size_t n = c.size();
  const std::size_t m = mobile ? mobile->size() : n;
  const double d = p.diameter;
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = mobile ? (*mobile)[k] : k;
    if (c.frozen[i] || c.length[i] < c.div_length[i]) continue;
    const double m = 0.5 * c.mass[i];
    const double ld = rod_length_from_area(m, d);
    // Tips where the mother's tips were: centres at -+ (l - l_d)/2 along the axis.
    const double off = 0.5 * (c.length[i] - ld);
    const double x = c.x[i], y = c.y[i], ux = c.ux[i], uy = c.uy[i];
    const std::int64_t id_a = next_id++, id_b = next_id++;
    auto turned = [&](std::int64_t id, double& vx, double& vy) {
      const double eps = p.division_angle_noise *
                         random_symmetric(seed, RngStream::DivisionAngle, static_cast<std::uint64_t>(id));
      const double cs = std::cos(eps), sn = std::sin(eps);
      vx = cs * ux - sn * uy;
      vy = sn * ux + cs * uy;
    };
    double ax, ay, bx, by;
    turned(id_a, ax, ay);
    turned(id_b, bx, by);
    c.x[i] = x - off * ux; c.y[i] = y - off * uy; c.ux[i] = ax; c.uy[i] = ay;
    c.length[i] = ld; c.mass[i] = m; c.id[i] = id_a; c.div_length[i] = division_length(p, seed, id_a);
    c.add(x + off * ux, y + off * uy, bx, by, ld, m, division_length(p, seed, id_b), id_b, c.lineage[i]);
    out.emplace_back(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(c.size() - 1));
  }
  if (mobile)
    for (const auto& ab : out) mobile->push_back(ab.second);
  return out;
}

}  // namespace colony
