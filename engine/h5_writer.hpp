// The result file: HDF5, strict H5MD 1.1 with the units module (docs/ARCHITECTURE.md, "Result
// file"; tests/h5md/check_h5md.py checks the rules on a file of every scene).
//
//   /h5md                       version [1,1]; author (name: output.author, or "unknown"),
//                               creator (colony, its version); modules/units (version, system SI)
//   /particles/cells/box        dimension (scalar), boundary [D], edges [D] (um)
//   /particles/cells/NAME/{step,time,value}   value (frame, cell[, D]): position (um), image
//                               (periodic strip: how many widths x was wrapped by), orientation,
//                               length (um), id (fill -1: no cell in that slot), lineage (the id
//                               of the founding cell), frozen, nutrient (c at the cell) and
//                               growth_rate (phi f(c), 1/h; 0 for a frozen cell). The cell count
//                               grows, so later columns of early frames hold fill values.
//   /observables/NAME/{step,time,value}       metrics; front_profile (frame, bin) and
//                               front_profile_coordinate (bin centres: x in um, or the angle in
//                               rad for radial2d), NaN past a frame's own bins
//   /fields/nutrient/{step,time,value}        (frame, ny, nx), NaN outside each frame's window;
//                               with origin/{step,time,value} (frame, 2) um, shape/{..} (frame, 2)
//                               (ny, nx) and spacing (um): node (j, i) is at origin + (i+1/2,
//                               j+1/2) spacing. 1D scenes: /fields/{c,rho,v,p}/{step,time,value}
//                               (frame, node), nodes at (i + 1/2) spacing
//   /parameters/spec, resolved_spec (JSON text), cell_diameter (um)
//   /timing                     wall-clock figures only (never in /observables or /particles)
//   root attributes status (successful, unstable, cancelled), message, colony_format (2)
//
// Times are in h: their unit attribute says "3600 s" (H5MD's SI unit grammar: h is the hecto
// prefix there). Objects are created without modification times, so two runs of one spec give
// equal datasets outside /timing. The file is written under a temporary name and renamed by
// commit(); a writer destroyed without commit removes its temporary, so no half file ever has
// the final name.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "engine/cells.hpp"
#include "engine/config.hpp"
#include "engine/measurements.hpp"
#include "engine/nutrient_field.hpp"

namespace colony {

class ResultWriter {
 public:
  explicit ResultWriter(std::string final_path);
  ~ResultWriter();
  ResultWriter(const ResultWriter&) = delete;
  ResultWriter& operator=(const ResultWriter&) = delete;

  // dimension 1 (agents1d): the box is [0, edge_x]; 2: x periodic over period_x (if > 0).
  // particles false (continuum scenes): no /particles group.
  void write_metadata(const RunConfig& config, double period_x, int dimension = 2, double edge_x = 0,
                      bool particles = true);
  void append_observables(const Metrics& m);
  // One snapshot of the cells. nutrient, growth_rate: per cell (c at the cell, phi f(c) in 1/h).
  void append_cells(std::int64_t step, double time, const Cells& cells, double period_x, int dimension,
                    const std::vector<double>& nutrient, const std::vector<double>& growth_rate);
  void append_nutrient(std::int64_t step, double time, const NutrientField& field);
  // h(x) (strip) or R(theta) (radial) per bin, um, with the bins' centres.
  void append_front_profile(std::int64_t step, double time, const FrontProfile& front);
  // A 1D field on a fixed grid of node spacing `spacing` (nodes at (i + 1/2) spacing):
  // /fields/NAME/{step,time,value (frame, node)}, spacing (um) beside them. unit: H5MD unit
  // string, "" for dimensionless.
  void append_field_1d(const std::string& name, std::int64_t step, double time,
                       const std::vector<double>& values, double spacing, const char* unit);
  void write_timing(const std::vector<std::pair<std::string, double>>& figures);
  // Writes out what HDF5's caches hold (chunks, metadata), so that the free space ensure_space
  // sees is the space left; the run calls it after every snapshot.
  void flush();
  void set_status(const std::string& status, const std::string& message);
  void commit();

  // Size of the file as written so far (bytes; what a result-size limit is checked against).
  std::int64_t bytes() const;
  const std::string& final_path() const { return final_path_; }
  const std::string& temporary_path() const { return tmp_path_; }

 private:
  struct Series;  // one H5MD time-dependent element: step, time, value
  // rank 1: (frame); 2: (frame, n); 3: (frame, n, components). unit: of value ("" none).
  Series& series(const std::string& group, int rank, std::int64_t type, double fill, const char* unit,
                 std::uint64_t components = 1);
  void append_frame(Series& s, std::int64_t step, double time, const void* data, std::size_t n,
                    std::size_t components);

  void ensure_space(std::size_t bytes) const;  // throws (No space left on device) when they would not fit

  std::string final_path_, tmp_path_;
  std::int64_t file_ = -1;
  std::map<std::string, Series*> series_;
  std::uint64_t nutrient_ny_ = 0, nutrient_nx_ = 0;  // the nutrient value's extent (largest window so far)
  bool committed_ = false;
};

}  // namespace colony
