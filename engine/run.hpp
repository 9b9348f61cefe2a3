// Running a simulation to its stop condition: the schedule of metrics and snapshots, progress
// reports, cancellation, and the result file. Shared by the command-line runner and the daemon.
#pragma once

#include <cstdint>
#include <string>

#include "engine/h5_writer.hpp"
#include "engine/measurements.hpp"
#include "engine/model.hpp"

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
};

struct RunOutcome {
  RunStatus status = RunStatus::Running;
  std::string message;
  std::int64_t steps = 0;
  std::int64_t cells = 0;
  double time = 0;
  double wall_seconds = 0;
};

// Runs `model` to its stop condition. Writes to `writer` (may be null) and commits it at the end,
// whatever the status. `progress_seconds`: wall time between progress reports.
RunOutcome run_simulation(Model& sim, ResultWriter* writer, RunObserver* observer,
                          double progress_seconds = 1.0);

}  // namespace colony
