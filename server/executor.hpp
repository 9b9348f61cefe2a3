// Where jobs run. The job store is the source of truth; an executor takes accepted jobs from it
// and reports what becomes of them. Two kinds: the local worker pool (server/worker_pool.hpp,
// the default) and a Slurm cluster (server/slurm_executor.hpp), which hands each run to sbatch
// and follows it there. Knows nothing of HTTP or of physics.
#pragma once

#include <string>
#include <vector>

namespace colony::server {

// What a run's outcome (api::JobOutcome::status, "successful", "unstable", "limit_reached",
// "cancelled"; not "suspended") means for its job: the final status and message it is stored with.
void final_status_of(const std::string& outcome, const std::string& message, std::string& status, std::string& stored);

class Executor {
 public:
  virtual ~Executor() = default;
  virtual std::string kind() const = 0;  // "local" or "slurm"
  virtual void start() = 0;
  virtual void notify() = 0;  // a job was queued
  // Asks the job to stop (DELETE). False if this executor does not run it.
  virtual bool cancel(const std::string& id) = 0;
  virtual void cancel_many(const std::vector<std::string>& ids) {
    for (const auto& id : ids) cancel(id);
  }
  // Stops taking jobs; the local pool waits up to `seconds` for its runs and suspends the rest
  // (they resume at the next start), Slurm's runs go on without the daemon (re-attached at the
  // next start).
  virtual void drain(double seconds) = 0;
  virtual void stop_now() = 0;
  virtual int busy() const = 0;  // jobs running now
  virtual int size() const = 0;  // jobs it runs at once (local: workers; slurm: its submission cap)
  virtual double cell_steps_total() const = 0;
  virtual double cell_steps_per_second() const = 0;
  // The result file being written by a running job, once it holds a snapshot ("" if none) and
  // how many of its snapshots are complete.
  virtual std::string live_file(const std::string& id, int* frames = nullptr) const = 0;
};

}  // namespace colony::server
