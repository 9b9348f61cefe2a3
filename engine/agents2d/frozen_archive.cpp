#include "engine/agents2d/frozen_archive.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "engine/agents2d/growth.hpp"

namespace colony {

namespace {

std::int64_t tile_of(double v, double tile) { return static_cast<std::int64_t>(std::floor(v / tile)); }

// Chebyshev dilation by r of a flag grid (nx x ny, row-major): out[t] = any flag within r.
std::vector<std::uint8_t> dilate(const std::vector<std::uint8_t>& in, std::int64_t nx, std::int64_t ny, int r) {
  std::vector<std::uint8_t> rows(in.size(), 0), out(in.size(), 0);
  for (std::int64_t y = 0; y < ny; ++y) {
    const std::uint8_t* a = &in[static_cast<std::size_t>(y * nx)];
    std::uint8_t* b = &rows[static_cast<std::size_t>(y * nx)];
    for (std::int64_t x = 0; x < nx; ++x)
      if (a[x])
        for (std::int64_t k = std::max<std::int64_t>(0, x - r); k <= std::min(nx - 1, x + r); ++k) b[k] = 1;
  }
  for (std::int64_t y = 0; y < ny; ++y)
    for (std::int64_t x = 0; x < nx; ++x)
      if (rows[static_cast<std::size_t>(y * nx + x)])
        for (std::int64_t k = std::max<std::int64_t>(0, y - r); k <= std::min(ny - 1, y + r); ++k)
          out[static_cast<std::size_t>(k * nx + x)] = 1;
  return out;
}

}  // namespace

FrozenArchive::Update FrozenArchive::update(Cells& c, std::vector<std::uint8_t>& keep, const PhysicsParams& p,
                                            std::uint64_t seed, double bin) {
  Update u;
  if (!enabled() || c.size() == 0) return u;
  const double T = tile_;
  // A mobile centre at Chebyshev tile distance >= reach + 1 from an archived tile is at least
  // reach tiles (>= bin) from every archived centre: restore within reach, archive beyond it.
  const int reach = this->reach(bin);
  const int far = reach + 1;
  const std::size_t n = c.size();

  // The tiles of the active cells, and which hold a mobile centre.
  std::int64_t ix0 = std::numeric_limits<std::int64_t>::max(), iy0 = ix0, ix1 = std::numeric_limits<std::int64_t>::min(),
               iy1 = ix1;
  std::size_t mobile = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    const std::int64_t ix = tile_of(c.x[i], T), iy = tile_of(c.y[i], T);
    ix0 = std::min(ix0, ix); ix1 = std::max(ix1, ix);
    iy0 = std::min(iy0, iy); iy1 = std::max(iy1, iy);
    mobile += c.frozen[i] ? 0 : 1;
  }
  if (mobile == 0) return u;  // nothing moves: keep the colony as it is
  // Widened by `far`, so that every tile near a mobile one is on the grid.
  ix0 -= far; iy0 -= far; ix1 += far; iy1 += far;
  const std::int64_t nx = ix1 - ix0 + 1, ny = iy1 - iy0 + 1;
  std::vector<std::uint8_t> moving(static_cast<std::size_t>(nx * ny), 0);
  auto at = [&](std::int64_t ix, std::int64_t iy) { return static_cast<std::size_t>((iy - iy0) * nx + (ix - ix0)); };
  for (std::size_t i = 0; i < n; ++i)
    if (keep[i] && !c.frozen[i]) moving[at(tile_of(c.x[i], T), tile_of(c.y[i], T))] = 1;
  const std::vector<std::uint8_t> near = dilate(moving, nx, ny, reach);
  const std::vector<std::uint8_t> nearish = dilate(near, nx, ny, 1);  // within `far`

  // Restore the archived tiles a mobile centre came within `reach` of (off the grid: too far).
  std::vector<std::uint8_t> back(ranges_.size(), 0);
  bool any = false;
  for (std::size_t r = 0; r < ranges_.size(); ++r) {
    const Range& g = ranges_[r];
    if (g.ix < ix0 || g.ix > ix1 || g.iy < iy0 || g.iy > iy1 || !near[at(g.ix, g.iy)]) continue;
    back[r] = 1;
    any = true;
  }
  if (any) {
    std::size_t kept = 0;
    std::vector<Range> left;
    for (std::size_t r = 0; r < ranges_.size(); ++r) {
      const Range g = ranges_[r];
      if (back[r]) {
        for (std::uint64_t k = g.begin; k < g.end; ++k) {
          c.add(x_[k], y_[k], ux_[k], uy_[k], length_[k], mass_[k], division_length(p, seed, id_[k]), id_[k], lineage_[k]);
          c.frozen.back() = 1;
          c.frozen_overlap.back() = frozen_overlap_[k];
          keep.push_back(1);
          ++u.restored;
        }
        continue;
      }
      // Moved down over the restored ones (kept <= begin: ranges are in array order).
      for (std::uint64_t k = g.begin; k < g.end; ++k, ++kept) {
        x_[kept] = x_[k]; y_[kept] = y_[k]; ux_[kept] = ux_[k]; uy_[kept] = uy_[k];
        length_[kept] = length_[k]; mass_[kept] = mass_[k]; frozen_overlap_[kept] = frozen_overlap_[k];
        id_[kept] = id_[k]; lineage_[kept] = lineage_[k];
      }
      left.push_back({g.ix, g.iy, kept - (g.end - g.begin), kept});
    }
    for (auto* v : {&x_, &y_, &ux_, &uy_, &length_, &mass_, &frozen_overlap_}) v->resize(kept);
    id_.resize(kept);
    lineage_.resize(kept);
    ranges_.swap(left);
  }

  // Take in the frozen cells of the tiles with no mobile centre within `far`, tile by tile.
  std::vector<std::tuple<std::int64_t, std::int64_t, std::uint32_t>> take;  // (iy, ix, cell)
  for (std::size_t i = 0; i < n; ++i) {  // the restored cells (>= n) are near a mobile one
    if (!keep[i] || !c.frozen[i]) continue;
    const std::int64_t ix = tile_of(c.x[i], T), iy = tile_of(c.y[i], T);
    if (nearish[at(ix, iy)]) continue;
    take.emplace_back(iy, ix, static_cast<std::uint32_t>(i));
  }
  std::sort(take.begin(), take.end());
  const std::size_t m = take.size();
  // Grown by half again when full: an exact reserve per build would copy the whole archive at
  // every build that adds to it.
  auto grow = [m](auto& v) {
    if (v.size() + m > v.capacity()) v.reserve(std::max(v.size() + m, v.capacity() + v.capacity() / 2));
  };
  for (auto* v : {&x_, &y_, &ux_, &uy_, &length_, &mass_, &frozen_overlap_}) grow(*v);
  grow(id_);
  grow(lineage_);
  for (std::size_t k = 0; k < m; ++k) {
    const auto [iy, ix, i] = take[k];
    if (k == 0 || std::get<0>(take[k - 1]) != iy || std::get<1>(take[k - 1]) != ix)
      ranges_.push_back({ix, iy, x_.size(), x_.size()});
    x_.push_back(c.x[i]); y_.push_back(c.y[i]); ux_.push_back(c.ux[i]); uy_.push_back(c.uy[i]);
    length_.push_back(c.length[i]); mass_.push_back(c.mass[i]); frozen_overlap_.push_back(c.frozen_overlap[i]);
    id_.push_back(c.id[i]); lineage_.push_back(c.lineage[i]);
    ranges_.back().end = x_.size();
    outer_ = std::max(outer_, std::hypot(c.x[i], c.y[i]) + 0.5 * c.length[i]);
    keep[i] = 0;
  }
  u.archived = m;
  return u;
}

CellView FrozenArchive::view() const {
  CellView v;
  v.x = x_.data(); v.y = y_.data(); v.ux = ux_.data(); v.uy = uy_.data();
  v.length = length_.data(); v.mass = mass_.data();
  v.n = x_.size();
  v.outer = outer_;
  return v;
}

double FrozenArchive::mass_sum() const {
  double m = 0;
  for (double v : mass_) m += v;
  return m;
}

std::size_t FrozenArchive::bytes() const {
  std::size_t b = ranges_.capacity() * sizeof(Range) + (id_.capacity() + lineage_.capacity()) * sizeof(std::int64_t);
  for (const auto* v : {&x_, &y_, &ux_, &uy_, &length_, &mass_, &frozen_overlap_}) b += v->capacity() * sizeof(double);
  return b;
}

void FrozenArchive::save(StateWriter& w) const {
  w.put("archive.x", x_); w.put("archive.y", y_); w.put("archive.ux", ux_); w.put("archive.uy", uy_);
  w.put("archive.length", length_); w.put("archive.mass", mass_); w.put("archive.frozen_overlap", frozen_overlap_);
  w.put("archive.id", id_); w.put("archive.lineage", lineage_);
  w.put("archive.ranges", ranges_);
  w.put("archive.outer", outer_);
}

void FrozenArchive::load(StateReader& r) {
  r.get("archive.x", x_); r.get("archive.y", y_); r.get("archive.ux", ux_); r.get("archive.uy", uy_);
  r.get("archive.length", length_); r.get("archive.mass", mass_); r.get("archive.frozen_overlap", frozen_overlap_);
  r.get("archive.id", id_); r.get("archive.lineage", lineage_);
  r.get("archive.ranges", ranges_);
  r.get("archive.outer", outer_);
  const std::size_t n = x_.size();
  if (n > 0 && !enabled()) throw StateError("checkpoint state: it holds archived cells, and this run's frozen archive is off");
  for (std::size_t s : {y_.size(), ux_.size(), uy_.size(), length_.size(), mass_.size(), frozen_overlap_.size(), id_.size(),
                        lineage_.size()})
    if (s != n) throw StateError("checkpoint state: the archived cell arrays differ in length");
  std::uint64_t at = 0;
  for (const Range& g : ranges_) {
    if (g.begin != at || g.end < g.begin || g.end > n) throw StateError("checkpoint state: the archive's tile ranges do not cover its cells");
    at = g.end;
  }
  if (at != n) throw StateError("checkpoint state: the archive's tile ranges do not cover its cells");
}

}  // namespace colony
