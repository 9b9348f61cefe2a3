// Running a simulation to its stop condition: the schedule of metrics and snapshots, progress
// reports, cancellation, and the result file. Shared by the command-line runner and the daemon.
#pragma once

#include <cstdint>
#include <limits>
#include <functional>
#include <string>

#include "engine/core/model.hpp"
#include "engine/output/h5_writer.hpp"
#include "engine/scenes/measurements.hpp"

namespace colony {

struct Progress {
  double fraction = 0;       // of the nearest stop condition, 0..1
  std::int64_t step = 0;
  std::int64_t cells = 0;
  double time = 0;           // simulated, h
  double wall_seconds = 0;
  double eta_seconds = -1;   // -1 while unknown
  double cell_steps = 0;     // mobile cells integrated, summed over steps so far
};

class RunObserver {
 public:
  virtual ~RunObserver() = default;
  virtual void on_progress(const Progress&) {}
  virtual void on_metrics(const Metrics&) {}
  // After each snapshot is written and flushed: the file being written (its temporary name),
  // which a reader in this process may open read-only to show the run so far.
  virtual void on_snapshot(const std::string& /*file*/) {}
  // Polled every step; true stops the run with status Cancelled (partial result kept).
  virtual bool cancel_requested() { return false; }
  // Polled every step; true stops the run to be resumed later (status Suspended): a checkpoint
  // is taken and the result is not committed (a daemon draining, a signal to colony run).
  virtual bool suspend_requested() { return false; }
  // After each checkpoint is durable.
  virtual void on_checkpoint(const Checkpoint&) {}
  // A resumed run, once its file (`file`, the temporary name) is rebuilt to the checkpoint: what
  // was reported before the checkpoint is what that file holds.
  virtual void on_resumed(const Checkpoint&, const std::string& /*file*/) {}
};

struct RunOutcome {
  RunStatus status = RunStatus::Running;
  std::string message;
  std::int64_t steps = 0;
  std::int64_t cells = 0;
  double time = 0;
  double wall_seconds = 0;   // of this attempt
  double total_wall_seconds = 0;  // of every attempt (resumed runs)
  int attempt = 1;
  int checkpoints = 0;       // taken in this attempt
};

struct RunOptions {
  double progress_seconds = 1.0;      // wall time between progress reports
  // Wall time between checkpoints (0: after every step; infinity: none but the one a suspension
  // takes). Checkpoints need a writer: without one there are none.
  double checkpoint_seconds = 60;
  std::string spec;                   // the resolved spec, recorded in every checkpoint
  // Resume: the checkpoint the writer (made with resuming = true) and the model go on from. Its
  // state is moved into the model's load (a 1e7-cell state is ~1 GB: the run keeps no copy).
  Checkpoint* resume = nullptr;
  // Called once the model has loaded it: a caller holding other checkpoints to fall back on
  // lets them go (they held the whole run's memory twice over after a resume).
  std::function<void()> loaded;
  // Continue: a finished run's final state (/checkpoint/state) the model starts from, in a new
  // file (its first frame is that state).
  const std::string* start_state = nullptr;
  // A continuation's parent, written to /parameters/parent (after the metadata, and again on
  // resume: it is not in the journal).
  struct Parent {
    std::string file, job;
    std::int64_t step = 0;
    double time = 0;
  };
  const Parent* parent = nullptr;
};

// Runs `model` to its stop condition. Writes to `writer` (may be null) and commits it at the end,
// whatever the status, but Suspended (the checkpoint and the work folder are kept instead).
RunOutcome run_simulation(Model& sim, ResultWriter* writer, RunObserver* observer, const RunOptions& options);
// Where a run's state (a checkpoint's, or a finished file's /checkpoint/state) stands: loaded
// into a model made from `config`. Throws StateError for a damaged state or another scene's.
struct StateSummary {
  std::int64_t steps = 0, cells = 0;
  double time = 0;
};
StateSummary summarize_state(const RunConfig& config, const std::string& state);
// Loads a run's state (as above) into `model`, made from the config it was saved with, leaving
// out the run loop's part: the model goes on from there under whatever drives it (benchmarks:
// the same colony under other numerics). Throws StateError as load_state does.
void load_model_state(Model& model, std::string state);

inline RunOutcome run_simulation(Model& sim, ResultWriter* writer, RunObserver* observer,
                                 double progress_seconds = 1.0) {
  RunOptions o;
  o.progress_seconds = progress_seconds;
  o.checkpoint_seconds = std::numeric_limits<double>::infinity();
  return run_simulation(sim, writer, observer, o);
}

}  // namespace colony
