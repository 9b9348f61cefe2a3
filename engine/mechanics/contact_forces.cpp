#include "engine/core/parallel.hpp"
#include "engine/mechanics/contact_forces.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <omp.h>

#include "engine/core/support.hpp"
#include "engine/mechanics/geometry.hpp"

namespace colony {

namespace {
constexpr std::size_t kStatBlock = 4096;  // fixed blocks: sums independent of thread count

// How far any point of a cell's axis can have moved since a reference pose: |dr| + a |du| +
// |da| bounds both end points, and so every point between them (a = l / 2 >= the axis
// half-length); (dx, dy), (du, dv): the moves of the centre and the axis, l and l_ref the
// lengths now and then.
inline double moved_bound(double dx, double dy, double du, double dv, double l, double l_ref) {
  return std::sqrt(dx * dx + dy * dy) + 0.5 * l * std::sqrt(du * du + dv * dv) + 0.5 * std::fabs(l - l_ref);
}

// resize(n), but a vector that must grow gets an eighth more than n, not twice its capacity:
// the per-pair buffers grow a little at most list builds, and doubling left up to half of each
// unused (seven of them at ~38 MB each at 1e6 cells, docs/BENCHMARKS.md).
template <class V>
void resize_snug(V& v, std::size_t n) {
  if (v.capacity() < n) v.reserve(n + n / 8);
  v.resize(n);
}
}  // namespace

ContactStats HertzContacts::compute(const Cells& c, const NeighbourList& list, double period_x,
                                    double E, double diameter, const Wall& wall,
                                    const Adhesion& adhesion) {
  const std::size_t nb = list.cell_start().empty() ? 0 : list.cell_start().size() - 1;  // 0: never built
  const PairView all{list.first().data(), list.second().data(), list.pairs(), list.built_pairs(),
                     list.cell_start().data(), list.cell_entries().data(), nb};
  const double t0 = wall_seconds();
  const double reach = diameter + std::max(adhesion.range, 0.0) + near_skin;
  // A forces-only pass keeps what the last full pass left, so that pass must have been on this
  // list (same build: the build may reorder cells) and these cells and pairs.
  const bool light = forces_only && !keep_jacobian && full_list_builds_ == list.builds() &&
                     fx.size() == c.size() && full_pairs_ == list.pairs();
  // With near_skin set (rkc1, rkc2), every pass evaluates the near pairs only: a full pass, or a
  // forces-only one whose marks no longer hold, first marks them again at its own pose (the
  // exact distance of every listed pair, no forces: remark). A listed pair left out is apart,
  // so its terms are +-0 and every sum is the whole list's, bit for bit; the per-pair buffers
  // then hold the near pairs only (a quarter of the list at the default skins).
  const bool via_near = near_skin > 0 && !keep_jacobian;
  if (light) {
    // The marks hold for the reach they were made with, and for the cells that were mobile then
    // (at the last marking: a full pass, or a pass whose marks had lapsed; a cell woken since
    // was not in the pose copy, so its movement is unknown). The 1e-9 keeps rounding in the
    // distances from mattering. A non-finite pose marks no pair near (set_pose rejects such
    // poses before any pass).
    patch_ok_ = !wall.enabled && !with_overlaps;
    bool near_ok = near_ready_ && near_cells_ == c.size() && near_reach_ == reach && near_skin_ == near_skin &&
                   c.frozen == near_frozen_ && moved_cells_apart(c, all, period_x, E, diameter, adhesion);
    if (!near_ok && via_near) {
      ++far_passes;
      near_reach_ = reach;
      near_skin_ = near_skin;
      remark(c, all, period_x, diameter);
      near_ok = true;
    }
    if (near_ok) {
      if (near_stale_ || (!patch_ok_ && !joined_p_.empty())) {
        const double g0 = wall_seconds();
        gather_near(all);
        near_gather_seconds += wall_seconds() - g0;
      }
      ++near_passes;
      const PairView near{near_i_.data(), near_j_.data(), near_i_.size(), near_built_,
                          near_start_.data(), near_entry_.data(), near_start_.size() - 1};
      // The cells mobile at the last marking are the mobile ones now (the flags are the same).
      ContactStats st =
          light_pass(c, near, period_x, E, diameter, wall, adhesion, near_h_, split_near, &ref_cell_);
      if (!joined_p_.empty())
        st.max_overlap = std::max(st.max_overlap, apply_joined(c, all, period_x, E, diameter, adhesion));
      if (with_overlaps) { stats_near_ = true; stats_gather_ = near_gathers; }
      near_seconds += wall_seconds() - t0;
      return st;
    }
    ++far_passes;
    const ContactStats st = light_pass(c, all, period_x, E, diameter, wall, adhesion, ph_, split_all, nullptr);
    if (with_overlaps) stats_near_ = false;
    far_seconds += wall_seconds() - t0;
    return st;
  }
  // A cell without pairs in the list has zero sums; the first full pass on a list writes them,
  // and later ones on the same list skip such cells (a radial colony at 1e6 has ~870,000, and
  // writing their six sums was ~a third of a full pass). The wall adds to every cell's sums,
  // so not with a wall.
  const bool skip_idle = !wall.enabled && idle_list_ == &list && idle_builds_ == list.builds() &&
                         idle_built_ == list.built_pairs() && idle_nb_ == nb && fx.size() >= nb;
  idle_list_ = wall.enabled ? nullptr : &list;
  idle_builds_ = list.builds();
  idle_built_ = list.built_pairs();
  idle_nb_ = nb;
  full_list_builds_ = list.builds();
  full_pairs_ = list.pairs();
  near_reach_ = reach;  // the pairs within it are marked near
  near_skin_ = near_skin;
  if (via_near) {
    remark(c, all, period_x, diameter);
    const PairView near{near_i_.data(), near_j_.data(), near_i_.size(), near_built_,
                        near_start_.data(), near_entry_.data(), near_start_.size() - 1};
    const ContactStats st = evaluate<true, false>(c, near, period_x, E, diameter, wall, adhesion, &near_h_, split_full,
                                                  nullptr, skip_idle, &all);
    stats_near_ = true;
    stats_gather_ = near_gathers;
    full_seconds += wall_seconds() - t0;
    return st;
  }
  // The whole list (keep_jacobian, or no near skin). No marks: a forces-only pass after it marks
  // the near pairs itself.
  stats_near_ = false;
  near_ready_ = false;
  const ContactStats st = evaluate<true, false>(c, all, period_x, E, diameter, wall, adhesion, nullptr, split_full,
                                                nullptr, skip_idle, &all);
  full_seconds += wall_seconds() - t0;
  return st;
}

ContactStats HertzContacts::light_pass(const Cells& c, const PairView& list, double period_x, double E,
                                       double diameter, const Wall& wall, const Adhesion& adhesion,
                                       std::vector<double>& overlaps, AdaptiveSplit& split,
                                       const std::vector<std::uint32_t>* mobile) {
  if (with_overlaps)
    return evaluate<false, true>(c, list, period_x, E, diameter, wall, adhesion, &overlaps, split, mobile);
  return evaluate<false, false>(c, list, period_x, E, diameter, wall, adhesion, nullptr, split, mobile);
}

double HertzContacts::moved_since_full(const Cells& c, double limit, std::size_t& past) {
  const std::size_t m = ref_cell_.size();
  ref_fast_.resize(m);
  std::uint8_t* __restrict fast = ref_fast_.data();
  const std::uint32_t* __restrict at = ref_cell_.data();
  const double* __restrict rx = ref_x_.data();
  const double* __restrict ry = ref_y_.data();
  const double* __restrict rux = ref_ux_.data();
  const double* __restrict ruy = ref_uy_.data();
  const double* __restrict rl = ref_len_.data();
  const double* __restrict x = c.x.data();
  const double* __restrict y = c.y.data();
  const double* __restrict ux = c.ux.data();
  const double* __restrict uy = c.uy.data();
  const double* __restrict len = c.length.data();
  double worst = 0;
  std::size_t count = 0;
#pragma omp parallel for simd schedule(static) reduction(max : worst) reduction(+ : count) if (m >= kParallelMinItems)
  for (std::size_t k = 0; k < m; ++k) {
    const std::uint32_t i = at[k];
    const double dx = x[i] - rx[k], dy = y[i] - ry[k], du = ux[i] - rux[k], dv = uy[i] - ruy[k];
    const double moved = moved_bound(dx, dy, du, dv, len[i], rl[k]);
    const bool far = !(moved <= limit);  // a non-finite pose counts as moved
    fast[k] = far ? 1 : 0;
    count += far ? 1 : 0;
    worst = std::max(worst, moved);
  }
  past = count;
  return worst;
}

void HertzContacts::mark_near(const Cells& c) {
  near_ready_ = false;
  if (!(near_skin > 0)) return;
  // The pose of every mobile cell at this marking (remark(): the near pairs are marked in
  // pnear_, then gathered into a list). A forces-only pass requires frozen cells to stay put.
  // Threaded, as gather_near is: run serially, the two cost a third of a full pass on a
  // W = 500 um strip.
  const std::size_t n = c.size();
  const std::uint8_t* __restrict frozen = c.frozen.data();
  parallel_prefix_count(n, mobile_slot_, [&](std::size_t i) { return frozen[i] == 0; });
  const std::size_t m = mobile_slot_[n];
  ref_cell_.resize(m); ref_x_.resize(m); ref_y_.resize(m); ref_ux_.resize(m); ref_uy_.resize(m); ref_len_.resize(m);
  const std::uint32_t* __restrict slot = mobile_slot_.data();
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t i = 0; i < n; ++i) {
    if (frozen[i]) continue;
    const std::uint32_t k = slot[i];
    ref_cell_[k] = static_cast<std::uint32_t>(i);
    ref_x_[k] = c.x[i]; ref_y_[k] = c.y[i]; ref_ux_[k] = c.ux[i]; ref_uy_[k] = c.uy[i]; ref_len_[k] = c.length[i];
  }
  near_cells_ = n;
  near_frozen_ = c.frozen;
  near_ready_ = true;
  near_stale_ = true;
}

void HertzContacts::gather_near(const PairView& v) {
  // The near pairs in pair order (so built ones first), with their per-cell entries: a built
  // cell's entries are its list entries whose pair is near, renumbered, in the same order.
  // Every loop is branch-free (about half the pairs are near, so a branch on it mispredicts
  // half the time, and the compiler turns a select of the index into one): a pair or entry
  // left out is written to its thread's own scratch slot past the end instead, a cache line
  // apart from the others' (with adjacent slots the two threads ran slower than one).
  constexpr std::size_t kPad = 16;  // uint32 per cache line
  const std::size_t np = v.np, nb = v.nb;
  const std::uint8_t* __restrict near = pnear_.data();
  parallel_prefix_count(np, slot_, [&](std::size_t p) { return near[p] != 0; });
  const std::uint32_t* __restrict slot = slot_.data();  // per pair: its index among the near ones
  const std::size_t total = slot[np];
  const std::size_t T = static_cast<std::size_t>(omp_get_max_threads());
  near_i_.resize(total + kPad * (T + 1)); near_j_.resize(total + kPad * (T + 1));
  near_built_ = slot[v.built];
  near_np_ = np;
  near_start_.resize(nb + 1);
  near_start_[0] = 0;
  const std::uint32_t* __restrict pi = v.pi;
  const std::uint32_t* __restrict pj = v.pj;
  const std::uint32_t* __restrict start = v.start;
  const std::uint32_t* __restrict entry = v.entry;
  std::uint32_t* __restrict ni = near_i_.data();
  std::uint32_t* __restrict nj = near_j_.data();
  std::uint32_t* __restrict ns = near_start_.data();
  // where = keep ? at : dump, as a mask (keep is 0 or 1).
  auto pick = [](std::size_t keep, std::size_t at, std::size_t dump) {
    const std::size_t m = std::size_t{0} - keep;
    return (at & m) | (dump & ~m);
  };
  // The cell loops split at equal entry counts: the frozen cells (the first part of a strip's
  // order) have few entries, so equal cell counts left the second thread ~4x the work.
  const std::uint32_t* entry_end = start + nb;
#pragma omp parallel if (np >= kParallelMinItems)
  {
    const std::size_t nt = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
    const std::size_t pad = kPad * (1 + t);
    auto cell_cut = [&](std::size_t k) -> std::size_t {
      if (k == 0 || nb == 0) return 0;
      if (k == nt) return nb;
      const std::uint32_t want = static_cast<std::uint32_t>(static_cast<std::uint64_t>(*entry_end) * k / nt);
      return static_cast<std::size_t>(std::lower_bound(start, entry_end, want) - start);
    };
    const std::size_t k0 = cell_cut(t), k1 = cell_cut(t + 1);
#pragma omp for schedule(static) nowait
    for (std::size_t p = 0; p < np; ++p) {
      const std::size_t at = pick(near[p], slot[p], total + pad);
      ni[at] = pi[p];
      nj[at] = pj[p];
    }
    for (std::size_t k = k0; k < k1; ++k) {
      std::uint32_t cnt = 0;
      for (std::uint32_t e = start[k]; e < start[k + 1]; ++e) cnt += near[entry[e] >> 1];
      ns[k + 1] = cnt;
    }
#pragma omp barrier
#pragma omp single
    {
      for (std::size_t k = 0; k < nb; ++k) ns[k + 1] += ns[k];
      near_entry_.resize(ns[nb] + kPad * (T + 1));
    }
    std::uint32_t* __restrict out = near_entry_.data();
    const std::size_t edump = ns[nb] + pad;
    for (std::size_t k = k0; k < k1; ++k) {
      std::size_t at = ns[k];
      for (std::uint32_t e = start[k]; e < start[k + 1]; ++e) {
        const std::uint32_t q = entry[e];
        const std::uint32_t keep = near[q >> 1];
        out[pick(keep, at, edump)] = 2 * slot[q >> 1] + (q & 1u);
        at += keep;
      }
    }
  }
  near_i_.resize(total); near_j_.resize(total); near_entry_.resize(near_start_[nb]);
  near_stale_ = false;
  ++near_gathers;
  joined_p_.clear();  // gathered with the others (their marks are set)
}

namespace {
// The offset r_i - r_j of a pair (nearest periodic image when inv_period > 0) and the two
// axis half-lengths a = l / 2 - d / 2.
struct PairOffset {
  double dx, dy, ai, aj;
};
inline PairOffset pair_offset(std::uint32_t i, std::uint32_t j, const double* __restrict x, const double* __restrict y,
                              const double* __restrict len, double period_x, double inv_period, double half_d) {
  double dx = x[i] - x[j];
  dx -= period_x * std::nearbyint(dx * inv_period);
  return {dx, y[i] - y[j], 0.5 * len[i] - half_d, 0.5 * len[j] - half_d};
}

// What the pair loop reads and writes, so that its body is one function over a range of pairs.
struct PairKernel {
  const std::uint32_t* __restrict pi;
  const std::uint32_t* __restrict pj;
  const double* __restrict x;
  const double* __restrict y;
  const double* __restrict ux;
  const double* __restrict uy;
  const double* __restrict len;
  double* __restrict ofx;
  double* __restrict ofy;
  double* __restrict ot;  // torque on first (2p) and on second (2p + 1)
  double* __restrict ok;
  double* __restrict oh;
  double* __restrict orot;
  double* __restrict jnx;  // the Jacobian data (null unless kept)
  double* __restrict jny;
  double* __restrict jli;
  double* __restrict jlj;
  double* __restrict jgap;
  std::uint8_t* __restrict near;  // mark_pairs: exact gap < near_reach
  double near_reach;
  double period_x, inv_period, esd, diameter, half_d, inv_d, adh, adh_reach, blend, inv_blend_sine;

  // Pairs [p0, p1); returns the largest overlap h/d among them.
  template <bool kFull, bool kOverlap = false>
  double run(std::size_t p0, std::size_t p1, bool keep) const {
    // Local copies: a store through one of the output pointers could alias the members, and
    // reloading them every pair made the loop 1.8x slower.
    const std::uint32_t* __restrict pi = this->pi;
    const std::uint32_t* __restrict pj = this->pj;
    const double* __restrict x = this->x;
    const double* __restrict y = this->y;
    const double* __restrict ux = this->ux;
    const double* __restrict uy = this->uy;
    const double* __restrict len = this->len;
    double* __restrict ofx = this->ofx;
    double* __restrict ofy = this->ofy;
    double* __restrict ot = this->ot;
    double* __restrict ok = this->ok;
    double* __restrict oh = this->oh;
    double* __restrict orot = this->orot;
    double* __restrict jnx = this->jnx;
    double* __restrict jny = this->jny;
    double* __restrict jli = this->jli;
    double* __restrict jlj = this->jlj;
    double* __restrict jgap = this->jgap;
    const double period_x = this->period_x, inv_period = this->inv_period, esd = this->esd;
    const double diameter = this->diameter, half_d = this->half_d, inv_d = this->inv_d;
    const double adh = this->adh, adh_reach = this->adh_reach, blend = this->blend;
    const double inv_blend_sine = this->inv_blend_sine;
    double hmax = 0;
#pragma omp simd reduction(max : hmax)
    for (std::size_t p = p0; p < p1; ++p) {
      const std::uint32_t i = pi[p], j = pj[p];
      const auto [dx, dy, ai, aj] = pair_offset(i, j, x, y, len, period_x, inv_period, half_d);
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
      if constexpr (kFull || kOverlap) oh[p] = h * inv_d;
      if constexpr (kFull) {
        ok[p] = 1.5 * esd * sh;
        // Inside the near-parallel blend the contact point slides along the axes at ~ (a_i + a_j)
        // per blend angle: a loaded pair resists relative rotation with ~ |F| (a_i + a_j) / angle.
        const double cb = ux[i] * ux[j] + uy[i] * uy[j];
        orot[p] = 1.0 - cb * cb < blend ? std::fabs(mag) * (ai + aj) * inv_blend_sine : 0.0;
        if (keep) {
          jnx[p] = nx; jny[p] = ny;
          jli[p] = sp.s * (ux[i] * ny - uy[i] * nx);
          jlj[p] = sp.t * (ux[j] * ny - uy[j] * nx);
          jgap[p] = dist - diameter;
        }
      }
      hmax = std::max(hmax, h * inv_d);
    }
    return hmax;
  }
};

// The near marks of pairs [p0, p1) at the cells' pose: exact axis distance below near_reach
// (closest_points_on_segments' exact pair; the blended distance is never shorter, and the exact
// one falls by at most how far the two axes move, moved_since_full), into near[p]: no blend, no
// force, one byte out per pair.
void mark_pairs(const PairKernel& K, std::size_t p0, std::size_t p1) {
  const std::uint32_t* __restrict pi = K.pi;
  const std::uint32_t* __restrict pj = K.pj;
  const double* __restrict x = K.x;
  const double* __restrict y = K.y;
  const double* __restrict ux = K.ux;
  const double* __restrict uy = K.uy;
  const double* __restrict len = K.len;
  std::uint8_t* __restrict near = K.near;
  const double period_x = K.period_x, inv_period = K.inv_period, half_d = K.half_d;
  const double r2 = K.near_reach * K.near_reach;
#pragma omp simd
  for (std::size_t p = p0; p < p1; ++p) {
    const std::uint32_t i = pi[p], j = pj[p];
    const auto [dx, dy, ai, aj] = pair_offset(i, j, x, y, len, period_x, inv_period, half_d);
    const ExactParams st =
        exact_closest_params(ux[i] * ux[j] + uy[i] * uy[j], ux[i] * dx + uy[i] * dy, ux[j] * dx + uy[j] * dy, ai, aj);
    const double ex = dx + st.s * ux[i] - st.t * ux[j];
    const double ey = dy + st.s * uy[i] - st.t * uy[j];
    near[p] = ex * ex + ey * ey < r2 ? 1 : 0;
  }
}

// The kernel for pairs (pi[p], pj[p]) of cells c, outputs unset (null).
PairKernel pair_kernel(const Cells& c, const std::uint32_t* pi, const std::uint32_t* pj, double period_x, double E,
                       double diameter, const Adhesion& adhesion, double blend_sin2) {
  PairKernel K{};
  K.pi = pi; K.pj = pj;
  K.x = c.x.data(); K.y = c.y.data(); K.ux = c.ux.data(); K.uy = c.uy.data(); K.len = c.length.data();
  K.period_x = period_x;
  K.inv_period = period_x > 0 ? 1.0 / period_x : 0.0;
  K.esd = E * std::sqrt(diameter);
  K.diameter = diameter;
  K.half_d = 0.5 * diameter;
  K.inv_d = 1.0 / diameter;
  K.adh = adhesion.range > 0 ? adhesion.cell : 0.0;
  K.adh_reach = diameter + adhesion.range;
  K.blend = blend_sin2;
  K.inv_blend_sine = 1.0 / std::sqrt(blend_sin2);
  return K;
}
}  // namespace

void HertzContacts::remark(const Cells& c, const PairView& all, double period_x, double diameter) {
  resize_snug(pnear_, all.np);
  PairKernel K = pair_kernel(c, all.pi, all.pj, period_x, 0.0, diameter, Adhesion{}, parallel_blend_sin2);
  K.near = pnear_.data();
  K.near_reach = near_reach_;
  const std::size_t np = all.np;
  constexpr std::size_t kBlock = 4096;  // each thread marks whole blocks (no shared cache lines)
  const std::size_t blocks = (np + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(static) if (np >= kParallelMinItems)
  for (std::size_t b = 0; b < blocks; ++b) mark_pairs(K, b * kBlock, std::min(np, (b + 1) * kBlock));
  mark_near(c);
  const double g0 = wall_seconds();
  gather_near(all);
  near_gather_seconds += wall_seconds() - g0;
}

bool HertzContacts::moved_cells_apart(const Cells& c, const PairView& all, double period_x, double E,
                                      double diameter, const Adhesion& adhesion) {
  const double limit = 0.5 * near_skin * (1 - 1e-9);
  std::size_t past = 0;
  if (moved_since_full(c, limit, past) <= limit) return true;
  if (past * 16 > ref_cell_.size()) return false;
  // Some cell moved past near_skin / 2 (in a 1e6-cell colony some cell of the ~1.3e5 mobile
  // ones nearly always does, late in a step: a daughter springing off its sister, a cell turning).
  // Only a pair with such a cell can have come into contact from outside the near pairs: those
  // pairs are evaluated here, and if none of them touches (or pulls), the near pairs alone give
  // the whole list's forces, bit for bit (the others add +-0). Otherwise, or when the moved
  // cells are many, the pass marks the near pairs again at its own pose (compute()).
  const std::size_t n = c.size();
  fast_.resize(n, 0);  // all 0 between calls
  // The flags are few (at most 1 in 16): skip them eight at a time where all are clear.
  fast_cells_.clear();
  const std::size_t m = ref_cell_.size();
  std::size_t k = 0;
  for (; k + 8 <= m; k += 8) {
    std::uint64_t word;
    std::memcpy(&word, ref_fast_.data() + k, sizeof word);
    if (word == 0) continue;
    for (std::size_t q = k; q < k + 8; ++q)
      if (ref_fast_[q]) fast_cells_.push_back(ref_cell_[q]);
  }
  for (; k < m; ++k)
    if (ref_fast_[k]) fast_cells_.push_back(ref_cell_[k]);
  for (const std::uint32_t i : fast_cells_) fast_[i] = 1;
  const std::uint8_t* near = pnear_.data();
  extra_i_.clear(); extra_j_.clear(); extra_p_.clear();
  auto consider = [&](std::size_t p) {
    if (near[p]) return;
    extra_i_.push_back(all.pi[p]);
    extra_j_.push_back(all.pj[p]);
    extra_p_.push_back(static_cast<std::uint32_t>(p));
  };
  for (const std::uint32_t i : fast_cells_) {
    if (i >= all.nb) continue;  // born since the build: all its pairs are appended ones
    for (std::uint32_t e = all.start[i]; e < all.start[i + 1]; ++e) {
      const std::uint32_t q = all.entry[e], p = q >> 1;
      const std::uint32_t other = (q & 1u) ? all.pi[p] : all.pj[p];
      if (fast_[other] && other < i) continue;  // counted from the other cell
      consider(p);
    }
  }
  for (std::size_t p = all.built; p < all.np; ++p)
    if (fast_[all.pi[p]] || fast_[all.pj[p]]) consider(p);
  for (const std::uint32_t i : fast_cells_) fast_[i] = 0;
  const std::size_t ne = extra_i_.size();
  if (ne * 8 > all.np) return false;
  efx_.resize(ne); efy_.resize(ne); et_.resize(2 * ne); eh_.resize(ne);
  PairKernel K = pair_kernel(c, extra_i_.data(), extra_j_.data(), period_x, E, diameter, adhesion, parallel_blend_sin2);
  K.ofx = efx_.data(); K.ofy = efy_.data(); K.ot = et_.data(); K.oh = eh_.data();
  K.run<false, true>(0, ne, false);
  // A pair that touches (or pulls) joins the near pairs: they are gathered again, still in pair
  // order, so each cell's sum runs over its nonzero terms in the whole list's order and the
  // forces stay the whole list's, bit for bit. Late in a step of a 1e6-cell colony some
  // daughter nearly always reaches a pair it was not near, and taking the whole list for the
  // rest of the step (~10 ms a pass against ~3 ms) was 7% of the run.
  std::size_t joined = 0;
  const std::size_t before = joined_p_.size();
  for (std::size_t k = 0; k < ne; ++k)
    if (efx_[k] != 0 || efy_[k] != 0 || eh_[k] != 0) {
      pnear_[extra_p_[k]] = 1;
      joined_p_.push_back(extra_p_[k]);
      ++joined;
    }
  if (joined > 0) {
    near_joined += static_cast<std::int64_t>(joined);
    if (near_stale_ || !patch_ok_ || joined_p_.size() > kMaxJoined) {
      near_stale_ = true;  // gathered again, with them
    } else {
      std::sort(joined_p_.begin() + static_cast<std::ptrdiff_t>(before), joined_p_.end());
      std::inplace_merge(joined_p_.begin(), joined_p_.begin() + static_cast<std::ptrdiff_t>(before), joined_p_.end());
    }
  }
  ++moved_cell_checks;
  return true;
}

double HertzContacts::apply_joined(const Cells& c, const PairView& all, double period_x, double E, double diameter,
                                   const Adhesion& adhesion) {
  const std::size_t nj = joined_p_.size();
  joined_i_.resize(nj); joined_j_.resize(nj);
  for (std::size_t r = 0; r < nj; ++r) { joined_i_[r] = all.pi[joined_p_[r]]; joined_j_[r] = all.pj[joined_p_[r]]; }
  jfx_.resize(nj); jfy_.resize(nj); jt_.resize(2 * nj); jh_.resize(nj);
  PairKernel K = pair_kernel(c, joined_i_.data(), joined_j_.data(), period_x, E, diameter, adhesion, parallel_blend_sin2);
  K.ofx = jfx_.data(); K.ofy = jfy_.data(); K.ot = jt_.data(); K.oh = jh_.data();
  const double hmax = K.run<false, true>(0, nj, false);
  // The mobile cells of the joined pairs (a frozen cell's sums are not a forces-only pass's).
  const std::size_t n = c.size();
  joined_flag_.resize(n, 0);
  joined_cells_.clear();
  for (std::size_t r = 0; r < nj; ++r)
    for (const std::uint32_t k : {joined_i_[r], joined_j_[r]})
      if (!c.frozen[k] && !joined_flag_[k]) { joined_flag_[k] = 1; joined_cells_.push_back(k); }
  std::sort(joined_cells_.begin(), joined_cells_.end());
  // Each cell's terms in the order a pass on the near pairs gathered with the joined ones sums
  // them: its built pairs (near entries, joined ones), then its appended ones, each ascending in
  // pair index. Near slot s holds the pair p with slot_[p] = s; a joined pair p (not near at the
  // gather) comes just before slot slot_[p]: key 2 s + 1 for the one, 2 slot_[p] for the other.
  const std::uint32_t* slot = slot_.data();
  const std::size_t near_total = near_i_.size();
  terms_.clear();
  auto add = [&](std::uint32_t k, bool appended, std::uint32_t key, bool joined, bool second, std::uint32_t at) {
    terms_.push_back({(static_cast<std::uint64_t>(k) << 33) | (static_cast<std::uint64_t>(appended) << 32) | key,
                      at, static_cast<std::uint8_t>(joined), static_cast<std::uint8_t>(second)});
  };
  for (const std::uint32_t k : joined_cells_)
    if (k + 1 < near_start_.size())
      for (std::uint32_t e = near_start_[k]; e < near_start_[k + 1]; ++e) {
        const std::uint32_t q = near_entry_[e];
        add(k, false, 2 * (q >> 1) + 1, false, (q & 1u) != 0, q >> 1);
      }
  for (std::size_t q = near_built_; q < near_total; ++q) {
    const std::uint32_t key = 2 * static_cast<std::uint32_t>(q) + 1;
    if (joined_flag_[near_i_[q]]) add(near_i_[q], true, key, false, false, static_cast<std::uint32_t>(q));
    if (joined_flag_[near_j_[q]]) add(near_j_[q], true, key, false, true, static_cast<std::uint32_t>(q));
  }
  for (std::size_t r = 0; r < nj; ++r) {
    const std::uint32_t p = joined_p_[r];
    const bool appended = p >= all.built;
    if (joined_flag_[joined_i_[r]]) add(joined_i_[r], appended, 2 * slot[p], true, false, static_cast<std::uint32_t>(r));
    if (joined_flag_[joined_j_[r]]) add(joined_j_[r], appended, 2 * slot[p], true, true, static_cast<std::uint32_t>(r));
  }
  // Two joined pairs with no near pair between them share a key: their index among the joined
  // (ascending in pair index) breaks the tie, as std::sort need not keep them in order.
  std::sort(terms_.begin(), terms_.end(), [](const JoinTerm& x, const JoinTerm& y) {
    return x.order != y.order ? x.order < y.order : x.at < y.at;
  });
  const double* nfx = pfx_.data();
  const double* nfy = pfy_.data();
  const double* nt = pt_.data();
  for (std::size_t a = 0; a < terms_.size();) {
    const std::uint32_t k = static_cast<std::uint32_t>(terms_[a].order >> 33);
    double sx = 0, sy = 0, st = 0;
    for (; a < terms_.size() && (terms_[a].order >> 33) == k; ++a) {
      const JoinTerm& t = terms_[a];
      const double fxp = t.joined ? jfx_[t.at] : nfx[t.at], fyp = t.joined ? jfy_[t.at] : nfy[t.at];
      if ((t.order >> 32) & 1u) {  // as evaluate adds an appended pair
        if (t.second) { sx -= fxp; sy -= fyp; }
        else { sx += fxp; sy += fyp; }
      } else {  // as evaluate's gather sums a built entry
        const double sign = 1.0 - 2.0 * static_cast<double>(t.second);
        sx += sign * fxp;
        sy += sign * fyp;
      }
      st += t.joined ? jt_[2 * t.at + t.second] : nt[2 * t.at + t.second];
    }
    fx[k] = sx; fy[k] = sy; torque[k] = st;
  }
  for (const std::uint32_t k : joined_cells_) joined_flag_[k] = 0;
  return hmax;
}

template <bool kFull, bool kOverlap>
ContactStats HertzContacts::evaluate(const Cells& c, const PairView& list, double period_x, double E,
                                     double diameter, const Wall& wall, const Adhesion& adhesion,
                                     std::vector<double>* light_h, AdaptiveSplit& split,
                                     const std::vector<std::uint32_t>* mobile, bool skip_idle,
                                     const PairView* whole) {
  static_assert(!(kFull && kOverlap), "a full pass fills the overlaps anyway");
  const std::size_t n = c.size();
  const std::size_t np = list.np;
  // Grown, never shrunk: the near-pair passes use a prefix, and resizing back up for every full
  // pass zero-filled the rest (1 ms per full pass on a W = 500 um strip, the other thread idle).
  if (pfx_.size() < np) { resize_snug(pfx_, np); resize_snug(pfy_, np); resize_snug(pt_, 2 * np); }
  if constexpr (kFull) {  // a forces-only pass keeps them
    resize_snug(pk_, np); resize_snug(pr_, np);
    if (!light_h) resize_snug(ph_, np);
  }
  fx.resize(n); fy.resize(n); torque.resize(n); stiffness.resize(n); max_overlap.resize(n);
  rotational_stiffness.resize(n);
  const bool keep = kFull && keep_jacobian;
  if (keep) {
    pair_nx.resize(np); pair_ny.resize(np); pair_lever_i.resize(np); pair_lever_j.resize(np); pair_gap.resize(np);
    wall_k.assign(wall.enabled ? n : 0, 0.0); wall_lever.assign(wall.enabled ? n : 0, 0.0);
  }
  if (light_h) resize_snug(*light_h, np);
  PairKernel K = pair_kernel(c, list.pi, list.pj, period_x, E, diameter, adhesion, parallel_blend_sin2);
  K.ofx = pfx_.data(); K.ofy = pfy_.data(); K.ot = pt_.data(); K.ok = pk_.data();
  K.oh = light_h ? light_h->data() : ph_.data();
  K.orot = pr_.data();
  if (keep) {
    K.jnx = pair_nx.data(); K.jny = pair_ny.data(); K.jli = pair_lever_i.data(); K.jlj = pair_lever_j.data();
    K.jgap = pair_gap.data();
  }
  K.near_reach = near_reach_;

  const std::uint32_t* __restrict pi = list.pi;
  const std::uint32_t* __restrict pj = list.pj;
  const double* __restrict ofx = pfx_.data();
  const double* __restrict ofy = pfy_.data();
  const double* __restrict ot = pt_.data();
  const double* __restrict ok = pk_.data();
  const double* __restrict oh = K.oh;
  const double* __restrict orot = pr_.data();
  const std::uint32_t* __restrict start = list.start;
  const std::uint32_t* __restrict entry = list.entry;
  const std::uint8_t* __restrict frozen = c.frozen.data();
  double* __restrict gfx = fx.data();
  double* __restrict gfy = fy.data();
  double* __restrict gt = torque.data();
  double* __restrict gk = stiffness.data();
  double* __restrict gr = rotational_stiffness.data();
  double* __restrict gh = max_overlap.data();
  const std::size_t nb = list.nb;  // cells known at the build
  const std::size_t built = list.built;
  const double* __restrict len = c.length.data();
  const double* __restrict y = c.y.data();
  const double* __restrict ux = c.ux.data();
  const double* __restrict uy = c.uy.data();
  const double esd = K.esd, half_d = K.half_d, inv_d = K.inv_d;
  const double inv_wall_blend = K.inv_blend_sine;
  const bool pull_on = adhesion.range > 0;
  // Idle cells (skip_idle): those without pairs in the whole list, of which `list` may be the
  // near part.
  const PairView& wl = whole ? *whole : list;
  auto idle = [&](std::size_t k) { return k < wl.nb && wl.start[k] == wl.start[k + 1]; };
  const std::uint32_t* mob = mobile ? mobile->data() : nullptr;
  const std::size_t nmob = mobile ? mobile->size() : 0;

  // Each thread owns a run of cells and the built pairs whose first cell is in it (the list's
  // first() is ascending over the built pairs), split where `split` says (equal pair counts at
  // first, then moved towards equal busy time per thread: any split gives the same forces), so
  // that a thread gathers
  // mostly what it computed itself, in its own cache. (With the pair and gather loops split
  // separately, the second core read most of its data from the first: 1.1x on two threads.)
  // Every cell's sums run over its entries in ascending pair order, so the forces are the same
  // for any thread count. The wall comes last for each cell, after the pairs appended since the
  // build (daughters), which one thread adds in pair order.
  double hmax = 0, frozen_wall_hmax = 0;
  busy_.assign(static_cast<std::size_t>(omp_get_max_threads()), 0.0);
  deferred_.resize(static_cast<std::size_t>(omp_get_max_threads()));
  std::size_t threads = 1;
#pragma omp parallel reduction(max : hmax, frozen_wall_hmax) if (np >= kParallelMinItems)
  {
    const double w0 = omp_get_wtime();
    const std::size_t T = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
    auto cell_cut = [&](std::size_t k) -> std::size_t {
      if (k == 0) return 0;
      if (k == T || built == 0) return n;
      const auto at = static_cast<std::size_t>(split.cut(k, T) * static_cast<double>(built));
      return pi[std::min(at, built - 1)];
    };
    auto first_pair = [&](std::size_t cell) {  // the first built pair whose first cell is >= cell
      return static_cast<std::size_t>(std::lower_bound(pi, pi + built, cell) - pi);
    };
    const std::size_t c0 = cell_cut(t), c1 = cell_cut(t + 1);
    const std::size_t p0 = first_pair(c0), p1 = first_pair(c1);
    const std::size_t appended = np - built;
    const std::size_t a0 = built + t * appended / T, a1 = built + (t + 1) * appended / T;
    double h_own = 0;
    auto run_pairs = [&](std::size_t q0, std::size_t q1) {
      if (q0 >= q1) return;
      h_own = std::max(h_own, K.run<kFull, kOverlap>(q0, q1, keep));
    };
    // A forces-only pass given the mobile cells (ascending) visits only those of its range: in a
    // large colony most cells are frozen.
    const bool by_list = !kFull && mob != nullptr;
    const std::size_t m0 = by_list ? static_cast<std::size_t>(std::lower_bound(mob, mob + nmob, c0) - mob) : c0;
    const std::size_t m1 = by_list ? static_cast<std::size_t>(std::lower_bound(mob, mob + nmob, c1) - mob) : c1;
    auto cell_at = [&](std::size_t q) -> std::size_t { return by_list ? mob[q] : q; };
    auto gather = [&](std::size_t k) {
      double sx = 0, sy = 0, st = 0, sk = 0, sh = 0, sr = 0;
      if (k < nb) {
        for (std::uint32_t e = start[k]; e < start[k + 1]; ++e) {
          const std::uint32_t q = entry[e], p = q >> 1;
          const double sign = 1.0 - 2.0 * static_cast<double>(q & 1u);  // branch-free: half the entries are seconds
          sx += sign * ofx[p];
          sy += sign * ofy[p];
          st += ot[q];
          if constexpr (kFull) {
            sk += ok[p];
            sr += orot[p];
          }
          if constexpr (kFull || kOverlap) sh = std::max(sh, oh[p]);
        }
      }
      gfx[k] = sx; gfy[k] = sy; gt[k] = st;
      if constexpr (kFull) { gk[k] = sk; gr[k] = sr; }
      if constexpr (kFull || kOverlap) gh[k] = sh;
    };
    // Whether all of cell k's built pairs lie in [lo, hi) (its entries ascend in pair index).
    auto pairs_within = [&](std::size_t k, std::size_t lo, std::size_t hi) {
      if (k >= nb || start[k] == start[k + 1]) return true;
      return (entry[start[k]] >> 1) >= lo && (entry[start[k + 1] - 1] >> 1) < hi;
    };
    // The pairs in chunks of about kChunkPairs, each followed by the sums of the cells whose
    // pairs are all done, so that a cell reads its pair terms from cache, not memory (the
    // gather was a third of a near-pair pass when it followed all the pairs). A cell with pairs
    // outside this thread's range (the other thread's, across the cut; a periodic strip's
    // wrapped ones) waits for the barrier. Each sum runs over the cell's entries in pair order
    // either way, so the forces are the same.
    constexpr std::size_t kChunkPairs = 2048;
    std::vector<std::uint32_t>& later = deferred_[t];
    later.clear();
    std::size_t q = m0;  // the next cell (in visiting order) to sum
    // Sums the cells before cell_end whose pairs are all among [p0, done); defers the others.
    auto sum_cells_before = [&](std::size_t cell_end, std::size_t done) {
      for (; q < m1 && cell_at(q) < cell_end; ++q) {
        const std::size_t k = cell_at(q);
        if (!kFull && frozen[k]) continue;
        if (kFull && skip_idle && idle(k)) continue;
        if (pairs_within(k, p0, done)) gather(k);
        else later.push_back(static_cast<std::uint32_t>(k));
      }
    };
    for (std::size_t pa = p0; pa < p1;) {
      std::size_t pb = p1, cell_b = c1;
      if (p1 - pa > kChunkPairs) {
        cell_b = std::max<std::size_t>(pi[pa + kChunkPairs], pi[pa] + 1);
        pb = static_cast<std::size_t>(std::lower_bound(pi + pa, pi + p1, cell_b) - pi);
        if (pb >= p1) cell_b = c1;
      }
      run_pairs(pa, pb);
      sum_cells_before(cell_b, pb);
      pa = pb;
    }
    sum_cells_before(c1, p1);  // cells past the last pair's first cell
    run_pairs(a0, a1);
    const double w1 = omp_get_wtime();
#pragma omp barrier
    const double w2 = omp_get_wtime();
    for (const std::uint32_t k : later) gather(k);
    busy_[t] = (w1 - w0) + (omp_get_wtime() - w2);  // the time this thread's share took
    if (t == 0) threads = T;
#pragma omp barrier
#pragma omp master
    {
      // The skipped cells that daughters' pairs reach: their sums start from zero here.
      // (All of the whole list's appended pairs: a skipped cell's may all be left out of `list`.)
      if (kFull && skip_idle) {
        for (std::size_t p = wl.built; p < wl.np; ++p)
          for (const std::uint32_t i : {wl.pi[p], wl.pj[p]})
            if (idle(i)) { gfx[i] = gfy[i] = gt[i] = gk[i] = gr[i] = gh[i] = 0; }
      }
      for (std::size_t p = built; p < np; ++p) {
        const std::uint32_t i = pi[p], j = pj[p];
        if (kFull || !frozen[i]) { gfx[i] += ofx[p]; gfy[i] += ofy[p]; gt[i] += ot[2 * p]; }
        if (kFull || !frozen[j]) { gfx[j] -= ofx[p]; gfy[j] -= ofy[p]; gt[j] += ot[2 * p + 1]; }
        if constexpr (kFull) {
          gk[i] += ok[p]; gh[i] = std::max(gh[i], oh[p]); gr[i] += orot[p];
          gk[j] += ok[p]; gh[j] = std::max(gh[j], oh[p]); gr[j] += orot[p];
        }
        if constexpr (kOverlap) {
          if (!frozen[i]) gh[i] = std::max(gh[i], oh[p]);
          if (!frozen[j]) gh[j] = std::max(gh[j], oh[p]);
        }
      }
    }
    if (wall.enabled) {
#pragma omp barrier
      for (std::size_t q = m0; q < m1; ++q) {
        const std::size_t k = cell_at(q);
        // A forces-only pass leaves a frozen cell's wall force as the last full pass made it
        // (frozen cells do not move), and its overlap too (frozen_wall_hmax_).
        if (!kFull && frozen[k]) continue;
        const double a = 0.5 * len[k] - half_d;
        // Parameter of the lowest axis point, blended to the centre for a near-horizontal rod
        // over |u_y| < the near-parallel blend's sine (a rod lying on the wall is a line contact
        // as much as two parallel rods are).
        const double s = -a * std::clamp(uy[k] * inv_wall_blend, -1.0, 1.0);
        const double low = y[k] + s * uy[k];
        const double gap = (low - wall.y) - half_d;
        const double pull = gap < adhesion.range && pull_on ? adhesion.substrate : 0.0;
        const double h = std::max(-gap, 0.0);
        if (h <= 0 && pull == 0) continue;
        h_own = std::max(h_own, h * inv_d);
        if (kFull && frozen[k]) frozen_wall_hmax = std::max(frozen_wall_hmax, h * inv_d);
        const double sh = std::sqrt(h);
        const double f = esd * h * sh - pull;
        gfy[k] += f;
        gt[k] += s * ux[k] * f;
        if constexpr (kFull) {
          gk[k] += 1.5 * esd * sh;
          // The lowest point moves end to centre over |u_y| < sine: rotational stiffness ~ |f| a / sine.
          gr[k] += std::fabs(uy[k]) * inv_wall_blend < 1.0 ? std::fabs(f) * a * inv_wall_blend : 0.0;
        }
        if (keep) { wall_k[k] = 1.5 * esd * sh; wall_lever[k] = s * ux[k]; }
      }
    }
    hmax = h_own;
  }
  split.update(busy_.data(), threads);
  if constexpr (kFull) frozen_wall_hmax_ = frozen_wall_hmax;
  else if (wall.enabled) hmax = std::max(hmax, frozen_wall_hmax_);

  ContactStats st;
  st.max_overlap = hmax;
  return st;
}

ContactStats HertzContacts::overlap_stats() const {
  // Sums over fixed blocks of pairs: the same for any thread count. After a pass on the near
  // pairs, block b's near pairs are [slot_[b kStatBlock], slot_[(b + 1) kStatBlock]) in pair
  // order, and every other pair of the block has no overlap: the same sums as the whole list's.
  const bool near = stats_near_;
  // The near pairs' overlaps are indexed by the gather they were written after; a pass without
  // overlaps that gathered the near pairs again since left them behind (Simulation always
  // measures after a pass that wrote them).
  if (near && stats_gather_ != near_gathers)
    throw std::logic_error("HertzContacts::overlap_stats: the near pairs were gathered again since the last pass with overlaps");
  const std::size_t np = near ? near_np_ : ph_.size();
  const double* __restrict h = near ? near_h_.data() : ph_.data();
  const std::size_t nblocks = (np + kStatBlock - 1) / kStatBlock;
  std::vector<double> bsum(nblocks, 0.0), bmax(nblocks, 0.0);
  std::vector<std::int64_t> bcount(nblocks, 0);
#pragma omp parallel for schedule(static) if (np >= kParallelMinItems)
  for (std::size_t b = 0; b < nblocks; ++b) {
    double s = 0, m = 0;
    std::int64_t k = 0;
    const std::size_t end = std::min(np, (b + 1) * kStatBlock);
    const std::size_t q0 = near ? slot_[b * kStatBlock] : b * kStatBlock;
    const std::size_t q1 = near ? slot_[end] : end;
    for (std::size_t p = q0; p < q1; ++p) {
      if (h[p] > 0) { s += h[p]; m = std::max(m, h[p]); ++k; }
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
