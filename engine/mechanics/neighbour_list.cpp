#include "engine/core/parallel.hpp"
#include "engine/mechanics/neighbour_list.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <omp.h>

#include "engine/mechanics/geometry.hpp"

namespace colony {

namespace {

using Grid = NeighbourGrid;

// The grid over the cells with keep[k] != 0 (all cells if keep is null): spatial_order must see
// the same grid as the build that follows it, which no longer has the dropped cells, or the
// order is not the build's bin order.
Grid make_grid(const Cells& c, double period_x, double bin, const std::vector<std::uint8_t>* keep = nullptr) {
  Grid g;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
  const std::size_t n = c.size();
  const std::uint8_t* kept = keep ? keep->data() : nullptr;
#pragma omp parallel for schedule(static) reduction(min : xmin, ymin) reduction(max : xmax, ymax) \
    if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) {
    if (kept && !kept[k]) continue;
    xmin = std::min(xmin, c.x[k]); xmax = std::max(xmax, c.x[k]);
    ymin = std::min(ymin, c.y[k]); ymax = std::max(ymax, c.y[k]);
  }
  if (!(xmin <= xmax)) xmin = xmax = ymin = ymax = 0;  // no cells
  g.y0 = ymin;
  g.bin_y = bin;
  g.ny = static_cast<int>((ymax - ymin) / bin) + 1;
  if (period_x > 0) {
    g.periodic = true;
    g.x0 = 0;
    g.nx = static_cast<int>(period_x / bin);
    // With fewer than 3 columns a wrapped stencil would visit a column twice: use one column
    // (the minimum image in the distance test then finds the right partner).
    if (g.nx < 3) g.nx = 1;
    g.bin_x = period_x / g.nx;
  } else {
    g.x0 = xmin;
    g.bin_x = bin;
    g.nx = static_cast<int>((xmax - xmin) / bin) + 1;
  }
  return g;
}

inline double wrap(double dx, double period_x) {
  return period_x > 0 ? dx - period_x * std::nearbyint(dx / period_x) : dx;
}

double max_cell_length(const Cells& c) {
  double l = 0;
  for (double v : c.length) l = std::max(l, v);
  return l;
}

inline double point_segment_distance(double px, double py, double ax, double ay, double bx,
                                     double by) {
  const double ex = bx - ax, ey = by - ay;
  const double len2 = ex * ex + ey * ey;
  double t = len2 > 0 ? ((px - ax) * ex + (py - ay) * ey) / len2 : 0.0;
  t = std::min(std::max(t, 0.0), 1.0);
  const double qx = ax + t * ex - px, qy = ay + t * ey - py;
  return std::sqrt(qx * qx + qy * qy);
}

}  // namespace

void spatial_order(const Cells& c, double period_x, double bin, const std::vector<std::uint8_t>& keep,
                   std::vector<std::uint32_t>& perm, std::vector<std::uint32_t>& key,
                   std::vector<std::uint32_t>& count) {
  const Grid g = make_grid(c, period_x, bin, &keep);
  const std::size_t nbins = static_cast<std::size_t>(g.nx) * g.ny;
  count.assign(nbins + 1, 0);
  key.resize(c.size());
  const std::size_t n = c.size();
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) key[k] = static_cast<std::uint32_t>(g.by(c.y[k]) * g.nx + g.bx(c.x[k]));
  for (std::size_t k = 0; k < n; ++k)
    if (keep[k]) ++count[key[k] + 1];
  for (std::size_t b = 0; b < nbins; ++b) count[b + 1] += count[b];
  perm.resize(count[nbins]);
  for (std::size_t k = 0; k < c.size(); ++k)
    if (keep[k]) perm[count[key[k]]++] = static_cast<std::uint32_t>(k);
}

void NeighbourList::build(const Cells& c, double period_x, double diameter, double skin,
                          double bin, double range) {
  skin_ = skin;
  diameter_ = diameter;
  ++builds_;
  const std::size_t n = c.size();
  ref_x0_.resize(n); ref_y0_.resize(n); ref_x1_.resize(n); ref_y1_.resize(n);
  base_.resize(n); bx_.resize(n); by_.resize(n); bux_.resize(n); buy_.resize(n); ba_.resize(n);
  ref_drift_.assign(n, 0.0);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) {
    const double a = 0.5 * (c.length[k] - diameter);
    ref_x0_[k] = c.x[k] - a * c.ux[k]; ref_y0_[k] = c.y[k] - a * c.uy[k];
    ref_x1_[k] = c.x[k] + a * c.ux[k]; ref_y1_[k] = c.y[k] + a * c.uy[k];
    rebase(c, k, 0.0);
  }
  i_.clear(); j_.clear();  // the capacity stays: the next list is about as long
  built_ = 0;
  csr_start_.assign(n + 1, 0);
  csr_entry_.clear();
  bins_ready_ = false;
  moved_.clear();
  moved_flag_.assign(n, 0);
  ref_bin_.resize(n);
  built_cells_ = n;
  if (n < 2) return;

  // Two cells can touch only if their centres are closer than (l_i + l_j)/2 (+ skin).
  bin = std::max(bin, max_cell_length(c) + skin + range);
  const Grid g = make_grid(c, period_x, bin);
  const std::size_t nbins = static_cast<std::size_t>(g.nx) * g.ny;
  bins_ = g;
  bins_ready_ = true;
  period_x_ = period_x;
  range_ = range;
  // Scratch kept between builds: fresh vectors of 1e6 entries cost more in page faults and
  // zeroing than the loops that fill them (a third of a build at 1e6 cells, bench_snapshot).
  std::vector<std::uint32_t>& start = scratch_start_;
  std::vector<std::uint32_t>& members = scratch_members_;
  std::vector<std::uint32_t>& key = scratch_key_;
  std::vector<std::uint32_t>& fill = scratch_fill_;
  start.assign(nbins + 1, 0);
  members.resize(n);
  key.resize(n);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) key[k] = static_cast<std::uint32_t>(g.by(c.y[k]) * g.nx + g.bx(c.x[k]));
  for (std::size_t k = 0; k < n; ++k) ++start[key[k] + 1];
  for (std::size_t b = 0; b < nbins; ++b) start[b + 1] += start[b];
  fill.assign(start.begin(), start.end() - 1);
  for (std::size_t k = 0; k < n; ++k) members[fill[key[k]]++] = static_cast<std::uint32_t>(k);
  // Each bin's mobile members, as positions in `members` (ascending): a frozen cell is paired
  // with mobile ones only, so it need not look at the frozen rest (most of a large colony).
  std::vector<std::uint32_t>& mstart = scratch_mstart_;
  std::vector<std::uint32_t>& mpos = scratch_mpos_;
  mstart.assign(nbins + 1, 0);
  mpos.clear();
  mpos.reserve(n);
  for (std::size_t b = 0; b < nbins; ++b) {
    for (std::uint32_t p = start[b]; p < start[b + 1]; ++p)
      if (!c.frozen[members[p]]) mpos.push_back(p);
    mstart[b + 1] = static_cast<std::uint32_t>(mpos.size());
  }

  const double reach = diameter + skin + range;
  auto consider = [&](std::uint32_t a, std::uint32_t b, std::vector<std::uint32_t>& oi,
                      std::vector<std::uint32_t>& oj) {
    if (c.frozen[a] && c.frozen[b]) return;
    const double dx = wrap(c.x[a] - c.x[b], period_x), dy = c.y[a] - c.y[b];
    const double rc = 0.5 * (c.length[a] + c.length[b]) + skin + range;
    if (dx * dx + dy * dy >= rc * rc) return;
    const double aa = 0.5 * (c.length[a] - diameter), ab = 0.5 * (c.length[b] - diameter);
    const SegmentPair sp =
        closest_points_on_segments(dx, dy, c.ux[a], c.uy[a], aa, c.ux[b], c.uy[b], ab, kExactDistance);
    if (sp.dx * sp.dx + sp.dy * sp.dy >= reach * reach) return;
    oi.push_back(a);
    oj.push_back(b);
  };

  // Half stencil: own bin (later members), east, and the three bins of the next row.
  static constexpr int kStencil[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
  auto scan_row = [&](int ry, std::vector<std::uint32_t>& oi, std::vector<std::uint32_t>& oj) {
    for (int rx = 0; rx < g.nx; ++rx) {
      const std::size_t b0 = static_cast<std::size_t>(ry) * g.nx + rx;
      if (start[b0] == start[b0 + 1]) continue;
      std::size_t near_bins[4];
      int nnear = 0;
      bool mobile_near = mstart[b0 + 1] > mstart[b0];
      for (const auto& s : kStencil) {
        int nx = rx + s[0];
        const int ny = ry + s[1];
        if (g.nx == 1 && s[0] != 0) continue;  // one wrapped column: only the row above
        if (g.periodic) nx = (nx + g.nx) % g.nx;
        if (nx < 0 || nx >= g.nx || ny >= g.ny) continue;
        near_bins[nnear] = static_cast<std::size_t>(ny) * g.nx + nx;
        mobile_near |= mstart[near_bins[nnear] + 1] > mstart[near_bins[nnear]];
        ++nnear;
      }
      // A bin of frozen cells with no mobile cell in it or in its stencil has no pairs to list
      // (the frozen interior: 87% of the cells of a radial colony at 1e6).
      if (!mobile_near) continue;
      for (std::uint32_t p = start[b0]; p < start[b0 + 1]; ++p) {
        const std::uint32_t a = members[p];
        const bool fa = c.frozen[a] != 0;
        if (fa) {  // the same pairs in the same order, from the mobile members only
          const std::uint32_t* m0 = mpos.data() + mstart[b0];
          const std::uint32_t* m1 = mpos.data() + mstart[b0 + 1];
          for (const std::uint32_t* q = std::upper_bound(m0, m1, p); q < m1; ++q) consider(a, members[*q], oi, oj);
        } else {
          for (std::uint32_t q = p + 1; q < start[b0 + 1]; ++q) consider(a, members[q], oi, oj);
        }
        for (int k = 0; k < nnear; ++k) {
          const std::size_t b1 = near_bins[k];
          if (fa) {
            for (std::uint32_t q = mstart[b1]; q < mstart[b1 + 1]; ++q) consider(a, members[mpos[q]], oi, oj);
          } else {
            for (std::uint32_t q = start[b1]; q < start[b1 + 1]; ++q) consider(a, members[q], oi, oj);
          }
        }
      }
    }
  };
  // Each thread scans one run of rows, in order, the runs cut at equal work (the mobile
  // members of a row and of the next, which its stencil reaches): the first thread's pairs go
  // straight into the list, the others' to a buffer each, appended in order after. The list is
  // the rows' pairs in row order whatever the thread count. (One buffer per row, kept between
  // builds, held a second copy of the whole list: 73 MB of the 1e6 run's heap peak.)
  const int T = n >= kParallelMinItems ? std::max(1, std::min(omp_get_max_threads(), g.ny)) : 1;
  std::vector<std::size_t>& row_cut = scratch_row_cut_;
  row_cut.assign(static_cast<std::size_t>(T) + 1, static_cast<std::size_t>(g.ny));
  row_cut[0] = 0;
  if (T > 1) {
    std::vector<double> work(static_cast<std::size_t>(g.ny) + 1, 0.0);
    auto row_mobile = [&](int ry) {
      const std::size_t b = static_cast<std::size_t>(ry) * g.nx;
      return static_cast<double>(mstart[b + g.nx] - mstart[b]);
    };
    for (int ry = 0; ry < g.ny; ++ry)
      work[ry + 1] = work[ry] + row_mobile(ry) + (ry + 1 < g.ny ? row_mobile(ry + 1) : 0.0) + 1e-3;
    for (int t = 1; t < T; ++t) {
      const double want = work[g.ny] * t / T;
      row_cut[t] = static_cast<std::size_t>(std::lower_bound(work.begin(), work.end(), want) - work.begin());
      row_cut[t] = std::clamp(row_cut[t], row_cut[t - 1], static_cast<std::size_t>(g.ny));
    }
  }
  part_i_.resize(static_cast<std::size_t>(T)); part_j_.resize(static_cast<std::size_t>(T));
#pragma omp parallel for schedule(static, 1) num_threads(T) if (T > 1)
  for (int t = 0; t < T; ++t) {
    std::vector<std::uint32_t>& oi = t == 0 ? i_ : part_i_[t];
    std::vector<std::uint32_t>& oj = t == 0 ? j_ : part_j_[t];
    oi.clear(); oj.clear();
    for (std::size_t ry = row_cut[t]; ry < row_cut[t + 1]; ++ry) scan_row(static_cast<int>(ry), oi, oj);
  }
  std::size_t total = i_.size();
  for (int t = 1; t < T; ++t) total += part_i_[t].size();
  // Room for the daughters' pairs until the next build (~1% of the list at 1e6 cells), grown
  // by an eighth at a time so that a list a little longer than the last is not copied again.
  if (i_.capacity() < total + total / 32) {
    i_.reserve(total + total / 8);
    j_.reserve(total + total / 8);
  }
  for (int t = 1; t < T; ++t) {
    i_.insert(i_.end(), part_i_[t].begin(), part_i_[t].end());
    j_.insert(j_.end(), part_j_[t].begin(), part_j_[t].end());
  }
  // The force pass splits the built pairs between threads by their first cell, so first() must
  // ascend. It does when the cells are in this grid's bin order (spatial_order with the same
  // bin, as Simulation does); otherwise a stable counting sort by first cell makes it so.
  built_ = i_.size();
  if (!std::is_sorted(i_.begin(), i_.end())) {
    ++sorts_;
    std::vector<std::uint32_t> at(n + 1, 0), si(built_), sj(built_);
    for (std::size_t p = 0; p < built_; ++p) ++at[i_[p] + 1];
    for (std::size_t k = 0; k < n; ++k) at[k + 1] += at[k];
    for (std::size_t p = 0; p < built_; ++p) { const std::uint32_t q = at[i_[p]]++; si[q] = i_[p]; sj[q] = j_[p]; }
    i_.swap(si); j_.swap(sj);
  }
  // Per-cell entries (counting sort over both sides, stable: ascending pair index per cell).
  csr_start_.assign(n + 1, 0);
  for (std::size_t p = 0; p < built_; ++p) { ++csr_start_[i_[p] + 1]; ++csr_start_[j_[p] + 1]; }
  for (std::size_t k = 0; k < n; ++k) csr_start_[k + 1] += csr_start_[k];
  csr_entry_.resize(2 * built_);
  {
    std::vector<std::uint32_t> fill(csr_start_.begin(), csr_start_.end() - 1);
    for (std::size_t p = 0; p < built_; ++p) {
      csr_entry_[fill[i_[p]]++] = static_cast<std::uint32_t>(2 * p);
      csr_entry_[fill[j_[p]]++] = static_cast<std::uint32_t>(2 * p + 1);
    }
  }
}

namespace {
inline double cell_drift(const Cells& c, std::size_t k, double diameter, const std::vector<double>& x0,
                         const std::vector<double>& y0, const std::vector<double>& x1,
                         const std::vector<double>& y1) {
  const double a = 0.5 * (c.length[k] - diameter);
  const double px0 = c.x[k] - a * c.ux[k], py0 = c.y[k] - a * c.uy[k];
  const double px1 = c.x[k] + a * c.ux[k], py1 = c.y[k] + a * c.uy[k];
  return std::max(point_segment_distance(px0, py0, x0[k], y0[k], x1[k], y1[k]),
                  point_segment_distance(px1, py1, x0[k], y0[k], x1[k], y1[k]));
}
}  // namespace

double NeighbourList::max_drift(const Cells& c) const {
  const std::size_t n = c.size();
  double worst = 0;
#pragma omp parallel for reduction(max : worst) schedule(static) if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) {
    if (c.frozen[k]) continue;
    worst = std::max(worst, cell_drift(c, k, diameter_, ref_x0_, ref_y0_, ref_x1_, ref_y1_));
  }
  return worst;
}

void NeighbourList::rebase(const Cells& c, std::size_t i, double base) {
  base_[i] = base;
  bx_[i] = c.x[i]; by_[i] = c.y[i]; bux_[i] = c.ux[i]; buy_[i] = c.uy[i];
  ba_[i] = 0.5 * (c.length[i] - diameter_);
}

double NeighbourList::tighten(const Cells& c) {
  const std::size_t n = c.size();
  double worst = 0;
#pragma omp parallel for reduction(max : worst) schedule(static) if (n >= kParallelMinItems)
  for (std::size_t k = 0; k < n; ++k) {
    if (c.frozen[k]) continue;
    const double d = cell_drift(c, k, diameter_, ref_x0_, ref_y0_, ref_x1_, ref_y1_);
    rebase(c, k, d);
    worst = std::max(worst, d);
  }
  return worst;
}

void NeighbourList::add_daughters(
    const std::vector<std::pair<std::uint32_t, std::uint32_t>>& divisions, const Cells& cells,
    const std::vector<double>& mother_bound, double turn_bound) {
  if (divisions.empty()) return;
  std::uint32_t n_new = 0;
  for (const auto& [m, d] : divisions) n_new = std::max(n_new, d + 1);
  daughter_of_.resize(n_new, -1);  // -1 everywhere between calls
  ref_x0_.resize(n_new); ref_y0_.resize(n_new); ref_x1_.resize(n_new); ref_y1_.resize(n_new);
  base_.resize(n_new); bx_.resize(n_new); by_.resize(n_new); bux_.resize(n_new); buy_.resize(n_new);
  ba_.resize(n_new);
  ref_drift_.resize(n_new, 0.0);
  moved_flag_.resize(n_new, 0);
  ref_bin_.resize(n_new);
  for (std::size_t k = 0; k < divisions.size(); ++k) {
    const auto [m, d] = divisions[k];
    if (bins_ready_) {  // the daughter's reference is its mother's: the same bin
      ref_bin_[d] = moved_flag_[m] ? ref_bin_[m] : scratch_key_[m];
      if (!moved_flag_[d]) { moved_flag_[d] = 1; moved_.push_back(d); }
    }
    daughter_of_[m] = static_cast<std::int32_t>(d);
    rebase(cells, m, mother_bound[k] + turn_bound);
    rebase(cells, d, mother_bound[k] + turn_bound);
    ref_x0_[d] = ref_x0_[m]; ref_y0_[d] = ref_y0_[m];
    ref_x1_[d] = ref_x1_[m]; ref_y1_[d] = ref_y1_[m];
    ref_drift_[d] = ref_drift_[m];
  }
  // The mothers' pairs, in pair order: the built ones from each mother's entries (a scan of the
  // whole list cost ~10 ms per growth step at 1e6 cells), the appended ones by a scan.
  const std::size_t p0 = i_.size();
  const std::size_t nb = csr_start_.empty() ? 0 : csr_start_.size() - 1;
  mother_pairs_.clear();
  for (const auto& md : divisions) {
    const std::uint32_t m = md.first;
    if (m < nb)
      for (std::uint32_t e = csr_start_[m]; e < csr_start_[m + 1]; ++e) mother_pairs_.push_back(csr_entry_[e] >> 1);
  }
  for (std::size_t p = built_; p < p0; ++p)
    if (daughter_of_[i_[p]] >= 0 || daughter_of_[j_[p]] >= 0) mother_pairs_.push_back(static_cast<std::uint32_t>(p));
  std::sort(mother_pairs_.begin(), mother_pairs_.end());
  mother_pairs_.erase(std::unique(mother_pairs_.begin(), mother_pairs_.end()), mother_pairs_.end());
  for (const std::uint32_t p : mother_pairs_) {
    const std::int32_t di = daughter_of_[i_[p]], dj = daughter_of_[j_[p]];
    if (di >= 0) { i_.push_back(static_cast<std::uint32_t>(di)); j_.push_back(j_[p]); }
    if (dj >= 0) { i_.push_back(i_[p]); j_.push_back(static_cast<std::uint32_t>(dj)); }
    if (di >= 0 && dj >= 0) {
      i_.push_back(static_cast<std::uint32_t>(di)); j_.push_back(static_cast<std::uint32_t>(dj));
    }
  }
  for (const auto& [m, d] : divisions) { i_.push_back(m); j_.push_back(d); }
  for (const auto& md : divisions) daughter_of_[md.first] = -1;
}

NeighbourList::Ref NeighbourList::ref(std::size_t k) const {
  Ref r;
  const double ex = ref_x1_[k] - ref_x0_[k], ey = ref_y1_[k] - ref_y0_[k], len = std::sqrt(ex * ex + ey * ey);
  r.x = 0.5 * (ref_x0_[k] + ref_x1_[k]);
  r.y = 0.5 * (ref_y0_[k] + ref_y1_[k]);
  r.a = 0.5 * len;
  if (len > 0) { r.ux = ex / len; r.uy = ey / len; }
  return r;
}

bool NeighbourList::refresh(const Cells& c, double threshold, std::size_t max_cells, double& largest,
                            const std::vector<std::uint32_t>* also, double reach_limit,
                            const std::vector<double>* per_cell) {
  const std::size_t n = c.size();
  decline_ = Decline::NotBuilt;
  if (!bins_ready_ || ref_x0_.size() != n || moved_flag_.size() != n || base_.size() != n || ref_drift_.size() != n)
    return false;
  // The bins find every pair within reach only for references no longer than the build's bins
  // allow (cells grow): a_i + a_j + reach <= one bin.
  const double reach = diameter_ + skin_ + range_;
  const double bin_min = std::min(bins_.bin_x, bins_.bin_y);
  const double a_max = 0.5 * (bin_min - reach);
  std::vector<std::uint32_t> batch;
  double rest = 0, farthest = 0;  // farthest: the largest reference_drift after this refresh
  also_flag_.resize(n, 0);
  if (also)
    for (const std::uint32_t k : *also)
      if (k < n) also_flag_[k] = 1;
  for (std::size_t k = 0; k < n; ++k) {
    if (c.frozen[k]) continue;
    const double b = drift_bound(c, k);
    const double own = per_cell && k < per_cell->size() ? (*per_cell)[k] : threshold;
    if (!(b <= own) || also_flag_[k]) {
      batch.push_back(static_cast<std::uint32_t>(k));
      farthest = std::max(farthest, ref_drift_[k] + b);
    } else {
      rest = std::max(rest, b);
      farthest = std::max(farthest, ref_drift_[k]);
    }
  }
  if (also)
    for (const std::uint32_t k : *also)
      if (k < n) also_flag_[k] = 0;
  decline_ = Decline::None;
  if (batch.empty()) { largest = rest; return true; }
  // Pairs appended since the build are summed by one thread: keep them a small share.
  if (batch.size() > max_cells) decline_ = Decline::Batch;
  else if (moved_.size() + batch.size() > std::max<std::size_t>(4096, built_cells_ / 8)) decline_ = Decline::Moved;
  else if (i_.size() - built_ > std::max<std::size_t>(4096, built_ / 8)) decline_ = Decline::Pairs;
  for (std::size_t s = 0; s < batch.size() && decline_ == Decline::None; ++s) {
    const std::uint32_t i = batch[s];
    if (!(0.5 * (c.length[i] - diameter_) <= a_max) || !std::isfinite(c.x[i]) || !std::isfinite(c.y[i]) ||
        !std::isfinite(c.ux[i]) || !std::isfinite(c.uy[i]))
      decline_ = Decline::Length;
  }
  if (decline_ == Decline::None && !(farthest <= reach_limit)) decline_ = Decline::Reach;
  if (decline_ != Decline::None) return false;
  // New references at the current poses, and their bins.
  for (const std::uint32_t i : batch) {
    ref_drift_[i] += drift_bound(c, i);
    const double a = 0.5 * (c.length[i] - diameter_);
    ref_x0_[i] = c.x[i] - a * c.ux[i]; ref_y0_[i] = c.y[i] - a * c.uy[i];
    ref_x1_[i] = c.x[i] + a * c.ux[i]; ref_y1_[i] = c.y[i] + a * c.uy[i];
    rebase(c, i, 0.0);
    ref_bin_[i] = static_cast<std::uint32_t>(bins_.by(c.y[i]) * bins_.nx + bins_.bx(c.x[i]));
    if (!moved_flag_[i]) { moved_flag_[i] = 1; moved_.push_back(i); }
  }
  // The moved cells by bin (the build's bins skip them).
  moved_by_bin_.clear();
  for (const std::uint32_t k : moved_) moved_by_bin_.push_back(static_cast<std::uint64_t>(ref_bin_[k]) << 32 | k);
  std::sort(moved_by_bin_.begin(), moved_by_bin_.end());
  // The pairs the batch already has: from the build's per-cell entries and the appended pairs.
  batch_slot_.resize(n, -1);
  for (std::size_t s = 0; s < batch.size(); ++s) batch_slot_[batch[s]] = static_cast<std::int32_t>(s);
  partners_.clear();
  const std::size_t nb = csr_start_.empty() ? 0 : csr_start_.size() - 1;
  for (std::size_t s = 0; s < batch.size(); ++s) {
    const std::uint32_t i = batch[s];
    if (i < nb)
      for (std::uint32_t e = csr_start_[i]; e < csr_start_[i + 1]; ++e) {
        const std::uint32_t p = csr_entry_[e] >> 1;
        partners_.push_back(static_cast<std::uint64_t>(s) << 32 | (i_[p] == i ? j_[p] : i_[p]));
      }
  }
  for (std::size_t p = built_; p < i_.size(); ++p) {
    if (batch_slot_[i_[p]] >= 0) partners_.push_back(static_cast<std::uint64_t>(batch_slot_[i_[p]]) << 32 | j_[p]);
    if (batch_slot_[j_[p]] >= 0) partners_.push_back(static_cast<std::uint64_t>(batch_slot_[j_[p]]) << 32 | i_[p]);
  }
  std::sort(partners_.begin(), partners_.end());
  const std::uint32_t* members = scratch_members_.data();
  const std::uint32_t* start = scratch_start_.data();
  const int nx = bins_.nx, ny = bins_.ny;
  std::vector<std::uint32_t> cand;
  for (std::size_t s = 0; s < batch.size(); ++s) {
    const std::uint32_t i = batch[s];
    const int bx = static_cast<int>(ref_bin_[i] % static_cast<std::uint32_t>(nx));
    const int by = static_cast<int>(ref_bin_[i] / static_cast<std::uint32_t>(nx));
    cand.clear();
    for (int oy = -1; oy <= 1; ++oy) {
      const int y = by + oy;
      if (y < 0 || y >= ny) continue;
      for (int ox = -1; ox <= 1; ++ox) {
        if (nx == 1 && ox != 0) continue;  // one wrapped column
        int x = bx + ox;
        if (bins_.periodic) x = (x + nx) % nx;
        if (x < 0 || x >= nx) continue;
        const std::uint32_t b = static_cast<std::uint32_t>(y * nx + x);
        for (std::uint32_t q = start[b]; q < start[b + 1]; ++q)
          if (!moved_flag_[members[q]]) cand.push_back(members[q]);
        const auto lo = std::lower_bound(moved_by_bin_.begin(), moved_by_bin_.end(), static_cast<std::uint64_t>(b) << 32);
        for (auto it = lo; it != moved_by_bin_.end() && (*it >> 32) == b; ++it) cand.push_back(static_cast<std::uint32_t>(*it));
      }
    }
    std::sort(cand.begin(), cand.end());  // pair order independent of the bins' layout
    const Ref ri = ref(i);
    const std::uint64_t key = static_cast<std::uint64_t>(s) << 32;
    const auto plo = std::lower_bound(partners_.begin(), partners_.end(), key);
    const auto phi = std::lower_bound(plo, partners_.end(), key + (std::uint64_t{1} << 32));
    for (const std::uint32_t j : cand) {
      if (j == i) continue;
      if (batch_slot_[j] >= 0 && j < i) continue;  // both re-referenced: the pair is i's to add when i < j
      if (std::binary_search(plo, phi, key | j)) continue;
      // The references' exact distance, as build() measures poses (nearest periodic image).
      const Ref rj = ref(j);
      const SegmentPair sp = closest_points_on_segments(wrap(ri.x - rj.x, period_x_), ri.y - rj.y, ri.ux, ri.uy, ri.a,
                                                        rj.ux, rj.uy, rj.a, kExactDistance);
      if (!(sp.dx * sp.dx + sp.dy * sp.dy >= reach * reach)) { i_.push_back(i); j_.push_back(j); }
    }
  }
  for (const std::uint32_t i : batch) batch_slot_[i] = -1;
  ++refreshes_;
  refreshed_cells_ += static_cast<std::int64_t>(batch.size());
  largest = rest;
  return true;
}

// Every field a state holds, in order, for a StateWriter or a StateReader.
template <class Archive>
void NeighbourList::state(Archive& a) {
  a.io("list.i", i_); a.io("list.j", j_);
  a.io("list.ref_x0", ref_x0_); a.io("list.ref_y0", ref_y0_); a.io("list.ref_x1", ref_x1_); a.io("list.ref_y1", ref_y1_);
  a.io("list.base", base_); a.io("list.bx", bx_); a.io("list.by", by_); a.io("list.bux", bux_); a.io("list.buy", buy_);
  a.io("list.ba", ba_);
  a.io("list.ref_drift", ref_drift_);
  a.io("list.built", built_);
  a.io("list.csr_start", csr_start_); a.io("list.csr_entry", csr_entry_);
  a.io("list.skin", skin_); a.io("list.diameter", diameter_);
  a.io("list.builds", builds_); a.io("list.sorts", sorts_); a.io("list.refreshes", refreshes_);
  a.io("list.refreshed_cells", refreshed_cells_);
  // Field by field: the struct's padding (after `periodic`) holds whatever the heap held, and a
  // state must be the same bytes for the same run.
  a.io("list.bins.x0", bins_.x0); a.io("list.bins.y0", bins_.y0);
  a.io("list.bins.bin_x", bins_.bin_x); a.io("list.bins.bin_y", bins_.bin_y);
  a.io("list.bins.nx", bins_.nx); a.io("list.bins.ny", bins_.ny); a.io("list.bins.periodic", bins_.periodic);
  a.io("list.bins_ready", bins_ready_); a.io("list.period_x", period_x_); a.io("list.range", range_);
  a.io("list.built_cells", built_cells_);
  a.io("list.ref_bin", ref_bin_); a.io("list.moved_flag", moved_flag_); a.io("list.moved", moved_);
  a.io("list.scratch_start", scratch_start_); a.io("list.scratch_members", scratch_members_);
  a.io("list.scratch_key", scratch_key_);
}

void NeighbourList::save(StateWriter& w) const { const_cast<NeighbourList&>(*this).state(w); }  // the writer only reads

void NeighbourList::load(StateReader& r) {
  state(r);
  if (i_.size() != j_.size() || built_ > i_.size()) throw StateError("checkpoint state: the neighbour list's pairs are inconsistent");
  // Scratch with an invariant between calls, grown with its fill value where it is too short.
  std::fill(batch_slot_.begin(), batch_slot_.end(), -1);
  std::fill(also_flag_.begin(), also_flag_.end(), std::uint8_t{0});
  std::fill(daughter_of_.begin(), daughter_of_.end(), -1);
}

}  // namespace colony
