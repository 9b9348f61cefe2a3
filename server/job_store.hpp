// The job store: one SQLite database (WAL) under the data dir, the source of truth for every
// job the daemon has accepted. Knows nothing of HTTP or of physics: specs, progress and metrics
// are opaque JSON here. Thread-safe (one connection behind a mutex).
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

struct sqlite3;

namespace colony::server {

// OGC API - Processes status codes.
inline constexpr const char* kAccepted = "accepted";
inline constexpr const char* kRunning = "running";
inline constexpr const char* kSuccessful = "successful";
inline constexpr const char* kFailed = "failed";
inline constexpr const char* kDismissed = "dismissed";
bool is_final_status(const std::string& s);
bool is_known_status(const std::string& s);

struct JobRecord {
  std::int64_t seq = 0;  // submission order
  std::string id;        // 32 hex digits, unguessable
  std::string process;
  nlohmann::json spec_given, spec_resolved;
  std::string status, message;
  double progress = 0;              // percent, 0..100
  nlohmann::json progress_detail;   // the last progress report (null before the first)
  nlohmann::json metrics;           // the last metrics sample (null before the first)
  std::string created, started, finished, updated;  // RFC 3339 UTC, "" when not yet
  std::string result_file;          // path of the result file, "" when none
  int attempts = 0;                 // times a worker started it
  bool cancel_requested = false;
  nlohmann::json checkpoint;        // the last one taken: {taken, step, time, attempt}; null: none
  std::string parent;               // a continuation: the job it goes on from ("" : none)
  std::string sweep;                // a run of a sweep: the sweep's job id ("" : none)
  int sweep_index = -1;             // its index in the sweep (0..), -1 for other jobs
  // The executor's handle of a job it handed on ("slurm:1234"); "" : the local worker pool. An
  // accepted job with a handle waits in that executor's queue and is not claimed again.
  std::string executor_ref;
};

// Process id of a sweep's own job: it never runs, its status is derived from its runs'.
inline constexpr const char* kSweepProcess = "sweep";

// A run of a sweep, to be inserted with it.
struct NewChild {
  std::string process;
  nlohmann::json given, resolved;
};

class QueueFull : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The disk holding the store is full (SQLITE_FULL): nothing was changed.
class StoreFull : public StoreError {
 public:
  using StoreError::StoreError;
};

struct JobFilter {
  std::vector<std::string> status, process;  // empty: any
  int limit = 100;
  std::int64_t before_seq = 0;  // > 0: only jobs submitted before this one (paging: next)
  std::int64_t after_seq = 0;   // > 0: only jobs submitted after this one (paging: prev)
  // created within [created_min, created_max], RFC 3339 UTC as utc_now_rfc3339 writes it; "" open.
  std::string created_min, created_max;
  // Seconds from started to finished (or to now while running); jobs not started are left out.
  std::optional<double> min_duration, max_duration;
  // "": jobs that are not runs of a sweep (sweeps themselves included); an id: that sweep's
  // runs; nullopt: every job.
  std::optional<std::string> sweep;
};

class JobStore {
 public:
  explicit JobStore(const std::string& path);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // A new job in status accepted; QueueFull when `max_queued` jobs are already waiting.
  JobRecord insert(const std::string& process, const nlohmann::json& given,
                   const nlohmann::json& resolved, std::int64_t max_queued, const std::string& parent = "");
  // A sweep and its runs in one transaction (all or nothing): the sweep's job (process
  // "sweep", never claimed) and one accepted job per child, each naming the sweep. QueueFull
  // when the runs would take the queue past `max_queued`. Returns the sweep's record.
  JobRecord insert_sweep(const nlohmann::json& given, const nlohmann::json& resolved,
                         const std::vector<NewChild>& children, std::int64_t max_queued);
  // A sweep's runs, by index.
  std::vector<JobRecord> sweep_children(const std::string& sweep_id);
  // An executor that hands jobs on (Slurm) records its handle and what its queue says:
  // status accepted (waiting there) or running, with a message. A final status goes by finish().
  void set_external(const std::string& id, const std::string& ref, const std::string& status, const std::string& message);
  // One more attempt of a running job (an executor's queue ran it again).
  void add_attempt(const std::string& id);
  // The checkpoint a worker just took (opaque JSON). It also resets the job's count of daemon
  // deaths (recover_interrupted): a job that keeps checkpointing makes progress.
  void set_checkpoint(const std::string& id, const nlohmann::json& checkpoint);
  // All metrics samples at once (a resumed run: those its result file holds).
  void replace_metrics(const std::string& id, const std::vector<nlohmann::json>& samples);
  std::optional<JobRecord> get(const std::string& id);
  std::vector<JobRecord> list(const JobFilter& f);  // newest first, without the specs (null)
  // The oldest accepted job no executor holds, now running (attempts + 1), or nothing. With
  // `hand_to` (an executor's handle prefix, "slurm:"): it stays accepted, held by that executor
  // (executor_ref = hand_to) until it says what became of it (set_external, requeue, finish).
  // Queued jobs with a cancel requested are dismissed on the way.
  std::optional<JobRecord> claim_next(const std::string& hand_to = "");
  void set_result_file(const std::string& id, const std::string& path);
  void set_progress(const std::string& id, double percent, const nlohmann::json& detail);
  // Appends metrics samples (numbered from 1 per job) and keeps the last as the job's metrics.
  void append_metrics(const std::string& id, const std::vector<nlohmann::json>& samples);
  // Samples numbered > after, oldest first, at most `limit` (the newest ones if there are more).
  std::vector<std::pair<std::int64_t, nlohmann::json>> metrics_since(const std::string& id,
                                                                      std::int64_t after, int limit);
  // running -> successful / failed / dismissed
  void finish(const std::string& id, const std::string& status, const std::string& message);
  // running -> accepted (at shutdown, or after a crash): progress and metrics cleared, and no
  // executor holds it any more.
  void requeue(const std::string& id, const std::string& message);
  // DELETE: accepted -> dismissed at once; running -> cancel_requested (the worker finishes it);
  // final -> dismissed (the caller removes its files). Returns the record after the change;
  // `previous`, when given, receives the status the change was made from.
  // A sweep: the same for every run of it at once (`running`, when given, receives the runs
  // that were running, which the caller must stop; `finished`, the final ones, whose files the
  // caller removes when the sweep itself was final), and the sweep's status follows theirs.
  std::optional<JobRecord> dismiss(const std::string& id, std::string* previous = nullptr,
                                   std::vector<std::string>* running = nullptr,
                                   std::vector<std::string>* finished = nullptr);
  // At start-up: jobs left running by a daemon that died are queued again (or dismissed if a
  // cancel had been asked). Returns their ids.
  // A job the daemon has now died under `max_attempts` times since its last checkpoint fails
  // instead ("N times"): a run that kills the daemon must not do so forever. Graceful drains do
  // not count.
  // Jobs handed on to an executor (executor_ref set) are left alone: that executor re-attaches.
  std::vector<std::string> recover_interrupted(int max_attempts = 3);
  // Jobs running or waiting in an executor's queue (executor_ref starting with `prefix`).
  std::vector<JobRecord> handed_on(const std::string& prefix);
  // A job an executor lost (its queue forgot it without an outcome): queued again to be handed
  // on afresh (it resumes from its checkpoint), or failed after `max_attempts` such losses
  // without a checkpoint in between. Returns true if it was queued again.
  bool requeue_lost(const std::string& id, const std::string& message, int max_attempts = 3);
  std::map<std::string, std::int64_t> count_by_status();

 private:
  void exec(const char* sql);
  // Recomputes a sweep's status, message and progress from its runs (mu_ held).
  void refresh_sweep_locked(const std::string& sweep_id);
  void refresh_sweep_of_locked(const std::string& child_id);
  sqlite3* db_ = nullptr;
  std::mutex mu_;
};

std::string utc_now_rfc3339();

}  // namespace colony::server
