// The worker pool: N threads take accepted jobs from the store in submission order, run them
// through api::run_job, and report progress and metrics to the store (batched) and to the event
// hub (at once). Knows nothing of HTTP.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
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

namespace colony::server {

struct WorkerOptions {
  int workers = 2;
  int threads_per_job = 1;        // OpenMP threads of each running job
  std::string data_dir;           // results go to data_dir/jobs/<id>/
  double store_flush_seconds = 0.5;  // progress and metrics reach the store at most this often
  colony::RunLimits limits;       // per job: colonyd --max-cells, --max-job-seconds, --max-result-bytes
};

// The statusInfo-shaped JSON of a job, as the hub publishes it (the HTTP layer adds links).
using StatusJson = std::function<nlohmann::json(const JobRecord&)>;
using Logger = std::function<void(const std::string&)>;

class WorkerPool : public Executor {
 public:
  WorkerPool(JobStore& store, EventHub& hub, WorkerOptions opt, StatusJson status_json, Logger log);
  ~WorkerPool() override;
  std::string kind() const override { return "local"; }
  void start() override;
  void notify() override;  // a job was queued
  // Asks the running job to stop (DELETE). False if no worker of this pool runs it.
  bool cancel(const std::string& id) override;
  // Stops taking jobs and waits up to `seconds` (< 0: for as long as they take) for the running
  // ones; those still running then, or when stop_now() is called, are stopped and put back in
  // the queue (they run again from the start at the next start-up).
  void drain(double seconds) override;
  void stop_now() override;
  int busy() const override { return busy_.load(); }
  int size() const override { return opt_.workers; }
  double cell_steps_total() const override;
  double cell_steps_per_second() const override;  // over the running jobs, from their last progress
  static std::string job_dir(const std::string& data_dir, const std::string& id);
  // The temporary result file of a job this pool is running, once a snapshot is in it ("" if
  // none): a reader in this process may open it read-only (HDF5 shares the open file).
  // frames: how many snapshots in it are complete (a later one may be half-written).
  std::string live_file(const std::string& id, int* frames = nullptr) const override;

 private:
  struct Running {
    std::atomic<bool> cancel{false};
    std::atomic<bool> requeue{false};
    double cell_steps = 0, wall = 0;  // last progress report
    std::string live_file;            // the result being written, once it holds a snapshot
    int live_frames = 0;              // snapshots in it, complete and flushed
  };
  void loop(int index);
  void run_one(const JobRecord& job);

  JobStore& store_;
  EventHub& hub_;
  WorkerOptions opt_;
  StatusJson status_json_;
  Logger log_;
  std::vector<std::thread> threads_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  bool stop_now_ = false;
  std::uint64_t wake_ = 0;
  std::map<std::string, std::shared_ptr<Running>> running_;
  std::atomic<int> busy_{0};
  double finished_cell_steps_ = 0;
};

}  // namespace colony::server
