#include "engine/parallel.hpp"
#include "engine/contact_forces.hpp"

#include <algorithm>
#include <cmath>


#include "engine/geometry.hpp"

namespace colony {

namespace {
constexpr std::size_t kStatBlock = 4096;  // fixed blocks: sums independent of thread count
}

ContactStats HertzContacts::compute(const Cells& c, const NeighbourList& list, double period_x,
                                    double E, double diameter, const Wall& wall,
                                    const Adhesion& adhesion) {
  // A forces-only pass keeps what the last full pass left, so that pass must have been on this
  // list (same build: the build may reorder cells) and these cells and pairs.
  const bool light = forces_only && !keep_jacobian && full_list_builds_ == list.builds() &&
                     fx.size() == c.size() && pk_.size() == list.pairs();
  if (light) return evaluate<false>(c, list, period_x, E, diameter, wall, adhesion);
  full_list_builds_ = list.builds();
  return evaluate<true>(c, list, period_x, E, diameter, wall, adhesion);
}

template <bool kFull>
ContactStats HertzContacts::evaluate(const Cells& c, const NeighbourList& list, double period_x, double E,
                                     double diameter, const Wall& wall, const Adhesion& adhesion) {
  const std::size_t n = c.size();
  const std::size_t np = list.pairs();
  pfx_.resize(np); pfy_.resize(np); pt_.resize(2 * np); pk_.resize(np); pr_.resize(np);
  ph_.resize(np);
  fx.resize(n); fy.resize(n); torque.resize(n); stiffness.resize(n); max_overlap.resize(n);
  rotational_stiffness.resize(n);
  const bool keep = kFull && keep_jacobian;
  if (keep) {
    pair_nx.resize(np); pair_ny.resize(np); pair_lever_i.resize(np); pair_lever_j.resize(np); pair_gap.resize(np);
    wall_k.assign(wall.enabled ? n : 0, 0.0); wall_lever.assign(wall.enabled ? n : 0, 0.0);
  }
  double* __restrict jnx = keep ? pair_nx.data() : nullptr;
  double* __restrict jny = keep ? pair_ny.data() : nullptr;
  double* __restrict jli = keep ? pair_lever_i.data() : nullptr;
  double* __restrict jlj = keep ? pair_lever_j.data() : nullptr;
  double* __restrict jgap = keep ? pair_gap.data() : nullptr;

  const std::uint32_t* __restrict pi = list.first().data();
  const std::uint32_t* __restrict pj = list.second().data();
  const double* __restrict x = c.x.data();
  const double* __restrict y = c.y.data();
  const double* __restrict ux = c.ux.data();
  const double* __restrict uy = c.uy.data();
  const double* __restrict len = c.length.data();
  double* __restrict ofx = pfx_.data();
  double* __restrict ofy = pfy_.data();
  double* __restrict ot = pt_.data();  // torque on first (2p) and on second (2p + 1)
  double* __restrict ok = pk_.data();
  double* __restrict oh = ph_.data();
  double* __restrict orot = pr_.data();

  const double esd = E * std::sqrt(diameter);
  const double inv_period = period_x > 0 ? 1.0 / period_x : 0.0;
  const double half_d = 0.5 * diameter;
  const double inv_d = 1.0 / diameter;
  const double adh = adhesion.range > 0 ? adhesion.cell : 0.0;
  const double adh_reach = diameter + adhesion.range;
  const double blend = parallel_blend_sin2;
  const double inv_blend_sine = 1.0 / std::sqrt(blend);

  double hmax = 0;
#pragma omp parallel for simd schedule(static) reduction(max : hmax) if (np >= kParallelMinItems)
  for (std::size_t p = 0; p < np; ++p) {
    const std::uint32_t i = pi[p], j = pj[p];
    double dx = x[i] - x[j];
    dx -= period_x * std::nearbyint(dx * inv_period);
    const double dy = y[i] - y[j];
    const double ai = 0.5 * len[i] - half_d, aj = 0.5 * len[j] - half_d;
    const SegmentPair sp = closest_points_on_segments(dx, dy, ux[i], uy[i], ai, ux[j], uy[j], aj, blend);
    const double dist2 = sp.dx * sp.dx + sp.dy * sp.dy;
    const double dist = std::sqrt(dist2);
    // Crossed axes (dist = 0) have no defined normal: push along j's perpendicular instead.
    const bool degenerate = dist < 1e-12;
    const double nx = degenerate ? -uy[j] : sp.dx / (degenerate ? 1.0 : dist);
    const double ny = degenerate ? ux[j] : sp.dy / (degenerate ? 1.0 : dist);
    const double h = std::max(diameter - dist, 0.0);
    const double sh = std::sqrt(h);
    const double mag = esd * h * sh - (dist < adh_reach ? adh : 0.0);
    const double fxp = mag * nx, fyp = mag * ny;
    ofx[p] = fxp;
    ofy[p] = fyp;
    // The contact point is the midpoint of p_i and p_j; (p_j - p_i) is parallel to F, so the
    // lever arm reduces to s u_i for i and t u_j for j.
    ot[2 * p] = sp.s * (ux[i] * fyp - uy[i] * fxp);
    ot[2 * p + 1] = -sp.t * (ux[j] * fyp - uy[j] * fxp);
    if constexpr (kFull) {
      ok[p] = 1.5 * esd * sh;
      oh[p] = h * inv_d;
      // Inside the near-parallel blend the contact point slides along the axes at ~ (a_i + a_j)
      // per blend angle: a loaded pair resists relative rotation with ~ |F| (a_i + a_j) / angle.
      const double cb = ux[i] * ux[j] + uy[i] * uy[j];
      orot[p] = 1.0 - cb * cb < blend ? std::fabs(mag) * (ai + aj) * inv_blend_sine : 0.0;
    }
    if (keep) {
      jnx[p] = nx; jny[p] = ny;
      jli[p] = sp.s * (ux[i] * ny - uy[i] * nx);
      jlj[p] = sp.t * (ux[j] * ny - uy[j] * nx);
      jgap[p] = dist - diameter;
    }
    hmax = std::max(hmax, h * inv_d);
  }

  // Gather per cell over its entries, in ascending pair order: the sums are the same for any
  // thread count. Pairs appended since the build (daughters) follow, in pair order.
  {
    const std::uint32_t* __restrict start = list.cell_start().data();
    const std::uint32_t* __restrict entry = list.cell_entries().data();
    double* __restrict gfx = fx.data();
    double* __restrict gfy = fy.data();
    double* __restrict gt = torque.data();
    double* __restrict gk = stiffness.data();
    double* __restrict gr = rotational_stiffness.data();
    double* __restrict gh = max_overlap.data();
    const std::size_t nb = list.cell_start().size() - 1;  // cells known at the build
    // Dynamic chunks: frozen cells (few entries, with their mobile neighbours only) sit
    // together in the build's spatial order, and static halves left one thread idle.
    const std::uint8_t* __restrict frozen = c.frozen.data();
#pragma omp parallel for schedule(dynamic, 256) if (np >= kParallelMinItems)
    for (std::size_t k = 0; k < n; ++k) {
      if (!kFull && frozen[k]) continue;
      double sx = 0, sy = 0, st = 0, sk = 0, sh = 0, sr = 0;
      if (k < nb) {
        for (std::uint32_t e = start[k]; e < start[k + 1]; ++e) {
          const std::uint32_t q = entry[e], p = q >> 1;
          const double sign = (q & 1u) ? -1.0 : 1.0;
          sx += sign * ofx[p];
          sy += sign * ofy[p];
          st += ot[q];
          if constexpr (kFull) {
            sk += ok[p];
            sr += orot[p];
            sh = std::max(sh, oh[p]);
          }
        }
      }
      gfx[k] = sx; gfy[k] = sy; gt[k] = st;
      if constexpr (kFull) { gk[k] = sk; gh[k] = sh; gr[k] = sr; }
    }
    for (std::size_t p = list.built_pairs(); p < np; ++p) {
      const std::uint32_t i = pi[p], j = pj[p];
      if (kFull || !frozen[i]) { gfx[i] += ofx[p]; gfy[i] += ofy[p]; gt[i] += ot[2 * p]; }
      if (kFull || !frozen[j]) { gfx[j] -= ofx[p]; gfy[j] -= ofy[p]; gt[j] += ot[2 * p + 1]; }
      if constexpr (kFull) {
        gk[i] += ok[p]; gh[i] = std::max(gh[i], oh[p]); gr[i] += orot[p];
        gk[j] += ok[p]; gh[j] = std::max(gh[j], oh[p]); gr[j] += orot[p];
      }
    }
  }

  if (wall.enabled) {
    const double inv_wall_blend = 1.0 / std::sqrt(parallel_blend_sin2);
    for (std::size_t k = 0; k < n; ++k) {
      const double a = 0.5 * len[k] - half_d;
      // Parameter of the lowest axis point, blended to the centre for a near-horizontal rod
      // over |u_y| < the near-parallel blend's sine (a rod lying on the wall is a line contact
      // as much as two parallel rods are).
      const double s = -a * std::clamp(uy[k] * inv_wall_blend, -1.0, 1.0);
      const double low = y[k] + s * uy[k];
      const double gap = (low - wall.y) - half_d;
      const double pull = gap < adhesion.range && adhesion.range > 0 ? adhesion.substrate : 0.0;
      const double h = std::max(-gap, 0.0);
      if (h <= 0 && pull == 0) continue;
      hmax = std::max(hmax, h * inv_d);
      if (!kFull && c.frozen[k]) continue;  // its forces are left as the last full pass made them
      const double sh = std::sqrt(h);
      const double f = esd * h * sh - pull;
      fy[k] += f;
      torque[k] += s * ux[k] * f;
      if constexpr (kFull) {
        stiffness[k] += 1.5 * esd * sh;
        // The lowest point moves end to centre over |u_y| < sine: rotational stiffness ~ |f| a / sine.
        rotational_stiffness[k] += std::fabs(uy[k]) * inv_wall_blend < 1.0 ? std::fabs(f) * a * inv_wall_blend : 0.0;
      }
      if (keep) { wall_k[k] = 1.5 * esd * sh; wall_lever[k] = s * ux[k]; }
    }
  }

  ContactStats st;
  st.max_overlap = hmax;
  return st;
}

ContactStats HertzContacts::overlap_stats() const {
  // Sums over fixed blocks of pairs: the same for any thread count.
  const std::size_t np = ph_.size();
  const std::size_t nblocks = (np + kStatBlock - 1) / kStatBlock;
  std::vector<double> bsum(nblocks, 0.0), bmax(nblocks, 0.0);
  std::vector<std::int64_t> bcount(nblocks, 0);
#pragma omp parallel for schedule(static) if (np >= kParallelMinItems)
  for (std::size_t b = 0; b < nblocks; ++b) {
    double s = 0, m = 0;
    std::int64_t k = 0;
    const std::size_t end = std::min(np, (b + 1) * kStatBlock);
    for (std::size_t p = b * kStatBlock; p < end; ++p) {
      if (ph_[p] > 0) { s += ph_[p]; m = std::max(m, ph_[p]); ++k; }
    }
    bsum[b] = s; bmax[b] = m; bcount[b] = k;
  }
  ContactStats st;
  for (std::size_t b = 0; b < nblocks; ++b) {
    st.sum_overlap += bsum[b];
    st.max_overlap = std::max(st.max_overlap, bmax[b]);
    st.contacts += bcount[b];
  }
  return st;
}

}  // namespace colony
