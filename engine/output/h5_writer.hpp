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
//   /checkpoint/state           the run's state when it ended (a StateWriter archive, u8; attribute
//                               version), from which `colony continue` goes on; absent when unstable
//
// Times are in h: their unit attribute says "3600 s" (H5MD's SI unit grammar: h is the hecto
// prefix there). Objects are created without modification times, so two runs of one spec give
// equal datasets outside /timing.
//
// While the run goes on, everything lives in the work folder OUT.h5.partial/ (locked by one
// writer at a time): result.h5, the HDF5 file being written (what a live view reads); journal,
// every frame appended to it since the metadata, as checksummed records, append-only; and the
// latest checkpoint (and the one before it). HDF5 1.10 cannot be trusted after a kill -9 in the
// middle of a write, the journal can: a resumed run rebuilds result.h5 from the journal up to its
// checkpoint's position and goes on. commit() renames result.h5 to the final name and removes the
// folder, so no half file ever has the final name (docs/ARCHITECTURE.md, "Checkpoints").
#pragma once

#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/nutrient/nutrient_field.hpp"
#include "engine/scenes/measurements.hpp"

namespace colony {

// A checkpoint: everything a run needs to go on as if it had never stopped (engine/core/run.cpp).
// Its file (work folder/checkpoint) is a StateWriter archive of these fields, in this order.
struct Checkpoint {
  std::string spec;                 // the resolved spec the run was started with (JSON text)
  std::string state;                // as read: the run's state, run loop and model (a StateWriter archive)
  std::uint64_t journal_bytes = 0;  // the result's journal up to this checkpoint
  std::int64_t step = 0;
  double time = 0;                  // simulated, h
  double wall_seconds = 0;          // wall time of every attempt up to here
  std::int32_t attempt = 1;         // which attempt took it (1: the first run)
  double taken_at = 0;              // seconds since the Unix epoch
  std::string file;                 // where it was read from (not written)
};

// What a finished result file holds to be continued from (read_final_state).
struct FinalState {
  std::string spec, resolved_spec;  // /parameters
  std::string state;                // /checkpoint/state ("" if the file has none: unstable, or older)
  std::string status;               // the root attribute
};
// Throws std::runtime_error for a file that is not a result file.
FinalState read_final_state(const std::string& path);

class ResultWriter {
 public:
  // resume false: a new run of final_path (an earlier run's work folder is cleared); true: the
  // folder is kept for resume(). Throws if another writer holds the folder.
  explicit ResultWriter(std::string final_path, bool resuming = false);
  ~ResultWriter();
  ResultWriter(const ResultWriter&) = delete;
  ResultWriter& operator=(const ResultWriter&) = delete;

  // The work folder of a run of final_path.
  static std::string work_dir(const std::string& final_path);
  // The intact checkpoints in final_path's work folder, newest first. Every checkpoint file that
  // was there but cannot be read (truncated, damaged, of another format) is described in
  // `refused`, if given.
  static std::vector<Checkpoint> checkpoints(const std::string& final_path,
                                             std::vector<std::string>* refused = nullptr);

  // dimension 1 (agents1d): the box is [0, edge_x]; 2: x periodic over period_x (if > 0).
  // particles false (continuum scenes): no /particles group.
  void write_metadata(const RunConfig& config, double period_x, int dimension = 2, double edge_x = 0,
                      bool particles = true);
  // After write_metadata, on a writer made with resuming = true: rebuilds the result from the
  // journal up to c.journal_bytes (checking every record) and cuts the journal there.
  void resume(const Checkpoint& c);
  // The model has loaded the checkpoint's state too: from now on a failure removes the work
  // folder like any run's (until then the checkpoints are kept, for the one before to be tried).
  void resumed();
  // Writes c to the work folder: the journal made durable first, then c atomically (temporary
  // name, fsync, rename; the previous one kept as a fallback). c.journal_bytes is set here; the
  // state is what write_state gives a sinking StateWriter (state_size bytes, as counted): it is
  // streamed to the temporary file here, never held whole. The syncs and the rename run on a
  // thread of their own while the run goes on; the next checkpoint, wait_checkpoint(), commit()
  // and the destructor wait for them. Throws a failure of the previous checkpoint's write.
  void checkpoint(Checkpoint& c, std::size_t state_size, const std::function<void(StateWriter&)>& write_state);
  // Waits for the checkpoint being written; throws if it failed.
  void wait_checkpoint();
  // The checkpoint whose write has completed since the last call (its state empty), if any.
  std::optional<Checkpoint> completed_checkpoint();
  // Seconds the checkpoint thread spent making them durable (the journal's and the file's syncs,
  // the renames), over every checkpoint so far; the writes themselves are on the run's thread.
  double checkpoint_write_seconds();
  void append_observables(const Metrics& m);
  // One snapshot of the cells. nutrient, growth_rate: per cell (c at the cell, phi f(c) in 1/h).
  void append_cells(std::int64_t step, double time, const Cells& cells, double period_x, int dimension,
                    const std::vector<double>& nutrient, const std::vector<double>& growth_rate);
  // Cells [begin, end) of a snapshot, as a CellSource fills them (x unwrapped; y, uy unused in
  // 1D; nutrient and growth_rate left empty when the model has none).
  struct CellBlock {
    std::vector<double> x, y, ux, uy, length, nutrient, growth_rate;
    std::vector<std::int64_t> id, lineage;
    std::vector<std::uint8_t> frozen;
  };
  // The particle series are written kCellBlock cells at a time, in chunks of kCellChunk cells,
  // shuffled and deflated: a snapshot of 1e7 cells is never whole in memory (one journal record
  // per block), and a block writes whole chunks.
  static constexpr std::size_t kCellBlock = 1u << 18, kCellChunk = 1u << 16;
  // One snapshot of n cells, filled block by block: fill(begin, end, block) sets every array of
  // block to end - begin entries.
  void append_cells(std::int64_t step, double time, std::size_t n, int dimension, double period_x,
                    const std::function<void(std::size_t, std::size_t, CellBlock&)>& fill);
  void append_nutrient(std::int64_t step, double time, const NutrientField& field);
  // h(x) (strip) or R(theta) (radial) per bin, um, with the bins' centres.
  void append_front_profile(std::int64_t step, double time, const FrontProfile& front);
  // A 1D field on a fixed grid of node spacing `spacing` (nodes at (i + 1/2) spacing):
  // /fields/NAME/{step,time,value (frame, node)}, spacing (um) beside them. unit: H5MD unit
  // string, "" for dimensionless.
  void append_field_1d(const std::string& name, std::int64_t step, double time,
                       const std::vector<double>& values, double spacing, const char* unit);
  // /checkpoint/state: the state the run ended in.
  // Streamed as checkpoint() streams its state.
  void write_final_state(std::size_t state_size, const std::function<void(StateWriter&)>& write_state);
  // The parent of a continued run: /parameters/parent, with its file, job and where it ended.
  void write_parent(const std::string& file, const std::string& job, std::int64_t step, double time);
  void write_timing(const std::vector<std::pair<std::string, double>>& figures);
  // Writes out what HDF5's caches hold (chunks, metadata), so that the free space ensure_space
  // sees is the space left; the run calls it after every snapshot.
  void flush();
  void set_status(const std::string& status, const std::string& message);
  void commit();
  // The run stopped to go on later: the destructor keeps the work folder (checkpoint, journal).
  void keep_for_resume() {
    keep_ = true;  // first: a failing last checkpoint must not take the earlier ones with it
    wait_checkpoint();
  }

  // Bytes of frames written so far (the journal's length: what a result-size limit is checked
  // against; the HDF5 file is about as large).
  std::int64_t bytes() const;
  const std::string& final_path() const { return final_path_; }
  const std::string& temporary_path() const { return tmp_path_; }

  struct Frame;  // one appended frame of one series, as the journal holds it

 private:
  struct Series;  // one H5MD time-dependent element: step, time, value
  // Appends frames to the file and, as one record, to the journal.
  void put(const std::vector<Frame>& frames);
  void put_hdf5(const Frame& f);
  void ensure_space(std::size_t bytes) const;  // throws (No space left on device) when they would not fit
  void create_file();
  void open_journal(bool resuming);

  std::string final_path_, dir_, tmp_path_;
  std::int64_t file_ = -1;
  int journal_ = -1, lock_ = -1;
  std::uint64_t journal_bytes_ = 0;
  std::map<std::string, Series*> series_;
  bool committed_ = false, keep_ = false;
  std::thread checkpointing_;           // the checkpoint being written
  std::exception_ptr checkpoint_error_;
  std::mutex checkpoint_mu_;
  std::optional<Checkpoint> completed_;  // written, not yet reported
  double write_seconds_ = 0;
};

}  // namespace colony
