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
  // The checkpoint a worker just took (opaque JSON). It also resets the job's count of daemon
  // deaths (recover_interrupted): a job that keeps checkpointing makes progress.
  void set_checkpoint(const std::string& id, const nlohmann::json& checkpoint);
  // All metrics samples at once (a resumed run: those its result file holds).
  void replace_metrics(const std::string& id, const std::vector<nlohmann::json>& samples);
  std::optional<JobRecord> get(const std::string& id);
  std::vector<JobRecord> list(const JobFilter& f);  // newest first, without the specs (null)
  // The oldest accepted job, now running (attempts + 1), or nothing.
  std::optional<JobRecord> claim_next();
  void set_result_file(const std::string& id, const std::string& path);
  void set_progress(const std::string& id, double percent, const nlohmann::json& detail);
  // Appends metrics samples (numbered from 1 per job) and keeps the last as the job's metrics.
  void append_metrics(const std::string& id, const std::vector<nlohmann::json>& samples);
  // Samples numbered > after, oldest first, at most `limit` (the newest ones if there are more).
  std::vector<std::pair<std::int64_t, nlohmann::json>> metrics_since(const std::string& id,
                                                                      std::int64_t after, int limit);
  // running -> successful / failed / dismissed
  void finish(const std::string& id, const std::string& status, const std::string& message);
  // running -> accepted (at shutdown, or after a crash): progress and metrics cleared.
  void requeue(const std::string& id, const std::string& message);
  // DELETE: accepted -> dismissed at once; running -> cancel_requested (the worker finishes it);
  // final -> dismissed (the caller removes its files). Returns the record after the change;
  // `previous`, when given, receives the status the change was made from.
  std::optional<JobRecord> dismiss(const std::string& id, std::string* previous = nullptr);
  // At start-up: jobs left running by a daemon that died are queued again (or dismissed if a
  // cancel had been asked). Returns their ids.
  // A job the daemon has now died under `max_attempts` times since its last checkpoint fails
  // instead ("N times"): a run that kills the daemon must not do so forever. Graceful drains do
  // not count.
  std::vector<std::string> recover_interrupted(int max_attempts = 3);
  std::map<std::string, std::int64_t> count_by_status();

 private:
  void exec(const char* sql);
  sqlite3* db_ = nullptr;
  std::mutex mu_;
};

std::string utc_now_rfc3339();

}  // namespace colony::server
