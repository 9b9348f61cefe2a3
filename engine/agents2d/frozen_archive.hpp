// The frozen interior of a colony, kept out of the step.
//
// A frozen cell far from every mobile one can take no part in the mechanics: pairs of two
// frozen cells exert no force (they are not listed), a frozen cell is only ever pushed by a
// mobile cell in contact with it, and it does not eat. radial2d at 1e6 cells has 88% of its
// cells so; they still cost the neighbour list (binned and reordered at every build), the
// per-cell arrays of the step (~0.5 KiB a cell with the list's share) and every whole-colony
// pass. Here they cost what snapshots, measurements and checkpoints read of them: pose,
// length, mass, the overlap they were frozen at, id and lineage (72 bytes).
//
// The archive works in square tiles of side `tile` on a fixed grid (origin (0, 0)), at list
// builds only, so that it never changes what a step sees between two builds:
//   - a tile is archived whole (its active cells, all frozen) when no mobile cell's centre lies
//     within 2 tiles of it (Chebyshev distance on the grid: >= 2 tile widths away);
//   - an archived tile is restored whole (its cells appended to the active ones, frozen, as
//     they were) when a mobile cell's centre comes within 1 tile of it.
// With tile >= the list's bin (longest cell + skin), a mobile cell that did not trigger a
// restore is at least one tile from every archived centre, further than any contact reaches
// before the next build (cells drift at most skin / 2 between builds). The step is then the
// same as with every cell active, up to the order in which cells are summed.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/output/state_archive.hpp"

namespace colony {

class FrozenArchive {
 public:
  // tile <= 0: off (nothing is ever archived).
  explicit FrozenArchive(double tile = 0) : tile_(tile) {}
  bool enabled() const { return tile_ > 0; }
  double tile() const { return tile_; }
  std::size_t size() const { return x_.size(); }

  struct Update {
    std::size_t restored = 0, archived = 0;
  };
  // At a list build, before the cells are reordered: first restores into `cells` the archived
  // tiles a mobile cell came near (appended, frozen, with their division lengths recomputed
  // from (seed, id) as division made them), then takes in the frozen cells of the tiles far
  // from every mobile cell, setting keep[i] = 0 for them (the build then leaves them out).
  // keep has one entry per cell on entry (cells it already clears are not considered) and on
  // return. `bin`: the list build's bin; restoring looks further when it exceeds the tile.
  Update update(Cells& cells, std::vector<std::uint8_t>& keep, const PhysicsParams& p, std::uint64_t seed, double bin);

  // How many tiles around a mobile centre update() restores, for a build of this bin: every
  // archived centre is then at least reach x tile from every mobile one.
  int reach(double bin) const { return bin > tile_ ? static_cast<int>(std::ceil(bin / tile_)) : 1; }
  CellView view() const;
  // Sum of the archived masses, in archive order.
  double mass_sum() const;
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }
  const std::vector<double>& ux() const { return ux_; }
  const std::vector<double>& uy() const { return uy_; }
  const std::vector<double>& length() const { return length_; }
  const std::vector<std::int64_t>& id() const { return id_; }
  const std::vector<std::int64_t>& lineage() const { return lineage_; }
  std::size_t tiles() const { return ranges_.size(); }  // ranges of cells (one or more per tile)
  std::size_t bytes() const;  // heap held

  void save(StateWriter& w) const;
  void load(StateReader& r);

 private:
  struct Range {
    std::int64_t ix, iy;         // the tile
    std::uint64_t begin, end;    // its cells in the arrays (a tile archived again adds a range)
  };
  double tile_ = 0;
  std::vector<double> x_, y_, ux_, uy_, length_, mass_, frozen_overlap_;
  std::vector<std::int64_t> id_, lineage_;
  std::vector<Range> ranges_;
  double outer_ = 0;  // no archived cell's outline reaches further than this from (0, 0), um
};

}  // namespace colony
