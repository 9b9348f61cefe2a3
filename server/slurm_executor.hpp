// The Slurm executor (colonyd --executor slurm): every accepted job becomes a Slurm batch job
// that runs `colony run SPEC -o result.h5 --report report.jsonl` on a compute node, in the job's
// folder under the data dir (which the compute nodes must see at the same path: a shared
// filesystem). The job store stays the source of truth:
//   - submitted: the job keeps its Slurm id (executor_ref "slurm:ID"); accepted while Slurm has
//     it pending, running once its run has started;
//   - progress, metrics and checkpoints come from the run's report file (JSON lines), the end of
//     the run from its last line; squeue says whether Slurm still has the job;
//   - a job Slurm requeues (preemption, scontrol requeue, a node failure with --requeue) starts
//     again under the same id and resumes from its checkpoint (colony run does that by itself);
//   - a job Slurm forgets without a final line (scancel by someone else, a node lost for good)
//     is queued again and resubmitted, and resumes from its checkpoint; after 3 such losses
//     without a checkpoint in between it fails (JobStore::requeue_lost);
//   - DELETE calls scancel (SIGTERM: the run takes a checkpoint and stops), then the job is
//     dismissed;
//   - colonyd may stop and start again: the runs go on in Slurm and are followed again
//     (their report files read from the start).
// Knows nothing of HTTP or of physics: it runs the colony program with paths and a spec.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/core/config.hpp"  // RunLimits: resource bounds, no physics
#include "server/event_hub.hpp"
#include "server/executor.hpp"
#include "server/job_store.hpp"
#include "server/worker_pool.hpp"  // StatusJson, Logger, job_dir

namespace colony::server {

struct SlurmOptions {
  std::string colony;     // the colony program, as the compute nodes reach it (absolute path)
  std::string data_dir;   // absolute; the same path on the compute nodes
  std::string partition, account, time;  // sbatch --partition, --account, --time ("" : Slurm's default)
  std::vector<std::string> extra;        // more sbatch arguments, as given (--slurm-extra, split on spaces)
  int threads_per_job = 1;               // --cpus-per-task and colony --threads
  int max_submitted = 1000;              // Slurm jobs of this daemon at once
  double poll_seconds = 2;               // squeue and the report files, this often
  double store_flush_seconds = 0.5;
  colony::RunLimits limits;              // passed to colony run: --max-cells, --max-wall-seconds, --max-result-bytes
};

class SlurmExecutor : public Executor {
 public:
  SlurmExecutor(JobStore& store, EventHub& hub, SlurmOptions opt, StatusJson status_json, Logger log);
  ~SlurmExecutor() override;
  std::string kind() const override { return "slurm"; }
  // Re-attaches to the Slurm jobs the store says it handed on, then follows and submits.
  void start() override;
  void notify() override;
  bool cancel(const std::string& id) override;
  void cancel_many(const std::vector<std::string>& ids) override;
  static std::string job_name(const std::string& id);  // sbatch --job-name: colony-<job id>
  // The daemon stops; the runs go on in Slurm (followed again at the next start).
  void drain(double seconds) override;
  void stop_now() override { drain(0); }
  int busy() const override;
  int size() const override { return opt_.max_submitted; }
  double cell_steps_total() const override;
  double cell_steps_per_second() const override;
  // A file another host is writing is not opened here (HDF5 1.10 has no safe concurrent reader
  // across processes without SWMR): no live pictures for Slurm runs, their files once done.
  std::string live_file(const std::string&, int* frames = nullptr) const override {
    if (frames) *frames = 0;
    return {};
  }
  // The batch script colonyd submits for a job (written to its folder as job.sh).
  std::string batch_script(const JobRecord& job) const;

 private:
  struct Tracked {
    std::string id, slurm_id;
    std::uint64_t offset = 0;      // bytes of the report file consumed
    bool replaying = false;        // re-attached: the report's history is read again
    bool started = false;          // a "start" line seen since submission
    bool ended = false;            // the run's final "end" line seen
    std::atomic<bool> cancel_sent{false};  // set by cancel() (an HTTP thread)
    std::atomic<bool> running{false};      // its run has started and not ended (busy())
    std::string slurm_state;       // last seen in squeue ("" : not yet, "gone" : forgotten)
    int gone_polls = 0;            // polls since Slurm stopped listing it without a final line
    std::atomic<double> cell_steps{0}, wall{0};
    std::int64_t samples = 0;      // metrics samples of the current attempt
    std::vector<nlohmann::json> pending;  // metrics not yet in the store
    nlohmann::json progress;       // the newest progress report, not yet in the store
    double last_flush = 0;
  };
  std::string find_submitted(const std::string& id) const;  // its Slurm job id, "" : none
  void loop();
  void submit_some();
  bool submit(const JobRecord& job);
  void poll_slurm();
  void read_report(Tracked& t);
  void handle_line(Tracked& t, const nlohmann::json& line);
  void flush(Tracked& t);
  void finish(Tracked& t, const std::string& status, const std::string& message);

  JobStore& store_;
  EventHub& hub_;
  SlurmOptions opt_;
  StatusJson status_json_;
  Logger log_;
  std::thread thread_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::uint64_t wake_ = 0;
  std::map<std::string, std::shared_ptr<Tracked>> tracked_;  // by job id
  std::map<std::string, int> submit_failures_;                // by job id
  double finished_cell_steps_ = 0;
  double pause_submissions_until_ = 0;
};

}  // namespace colony::server
