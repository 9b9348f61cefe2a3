// The result file: HDF5 laid out after H5MD 1.1.
//
//   /h5md                       version, author, creator
//   /particles/cells/box        dimension, boundary (periodic strip or open plane), edges
//   /particles/cells/{position,orientation,length,id,frozen}/{step,time,value}
//                               value is (frame, cell, [2]); the cell count grows, so later
//                               columns of early frames hold the fill value (id = -1)
//   /observables/NAME/{step,time,value}
//   /observables/front_profile/{step,time,value}   (frame, bin) at each snapshot; bins past a
//                               frame's own count (radial fronts gain bins) hold 0
//   /fields/nutrient/{step,time}, /fields/nutrient/frames/NNNNNN (ny, nx) with attributes
//                               origin (um), spacing (um), step, time (2D agent scenes)
//   /fields/{c,rho,v,p}/{step,time,value}   1D scenes: (frame, node), attribute spacing (um);
//                               agents1d writes c and rho (its biomass deposited on the grid)
//   /parameters/spec, /parameters/resolved_spec   JSON text
//   /timing                     wall-clock figures only (never in /observables or /particles)
//   root attributes status (successful, unstable, cancelled), message
//
// Objects are created without modification times, so two runs of one spec give equal datasets
// outside /timing. The file is written under a temporary name and renamed by commit(); a writer
// destroyed without commit removes its temporary, so no half file ever has the final name.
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

  // dimension 1 (1D scenes): the box is [0, edge_x]; 2: x periodic over period_x (if > 0).
  void write_metadata(const RunConfig& config, double period_x, int dimension = 2, double edge_x = 0);
  void append_observables(const Metrics& m);
  void append_cells(std::int64_t step, double time, const Cells& cells, double period_x);
  void append_nutrient(std::int64_t step, double time, const NutrientField& field);
  // h(x) (strip) or R(theta) (radial) per bin, um: /observables/front_profile, (frame, bin).
  void append_front_profile(std::int64_t step, double time, const std::vector<double>& heights);
  // A 1D field on a fixed grid of node spacing `spacing` (nodes at (i + 1/2) spacing):
  // /fields/NAME/{step,time,value (frame, node)}, attribute spacing on the group.
  void append_field_1d(const std::string& name, std::int64_t step, double time,
                       const std::vector<double>& values, double spacing);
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
  Series& series(const std::string& group, int rank, std::int64_t type, double fill);
  void append_frame(Series& s, std::int64_t step, double time, const void* data, std::size_t n,
                    std::size_t components);

  void ensure_space(std::size_t bytes) const;  // throws (No space left on device) when they would not fit

  std::string final_path_, tmp_path_;
  std::int64_t file_ = -1;
  std::map<std::string, Series*> series_;
  std::int64_t nutrient_frames_ = 0;
  bool committed_ = false;
};

}  // namespace colony
