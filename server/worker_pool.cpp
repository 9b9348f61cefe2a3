#include "server/worker_pool.hpp"

#include <chrono>
#include <filesystem>
#include <thread>

#include "api/job.hpp"
#include "api/runner.hpp"

namespace colony::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

void final_status_of(const std::string& outcome, const std::string& message, std::string& status, std::string& stored) {
  if (outcome == "successful") {
    status = kSuccessful;
    stored = message;
  } else if (outcome == "unstable") {
    status = kFailed;
    stored = "unstable: " + message + " (the result file keeps the last finite state)";
  } else if (outcome == "limit_reached") {
    status = kFailed;
    stored = "limit reached: " + message + "; partial result kept";
  } else if (outcome == "cancelled") {
    status = kDismissed;
    stored = "dismissed: " + message + "; partial result kept";
  } else {
    status = kFailed;
    stored = "internal error: " + message;
  }
}

std::string WorkerPool::job_dir(const std::string& data_dir, const std::string& id) {
  return (fs::path(data_dir) / "jobs" / id).string();
}

WorkerPool::WorkerPool(JobStore& store, EventHub& hub, WorkerOptions opt, StatusJson status_json, Logger log)
    : store_(store), hub_(hub), opt_(std::move(opt)), status_json_(std::move(status_json)), log_(std::move(log)) {}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
    for (auto& [id, r] : running_) { r->requeue = true; r->cancel = true; }
  }
  cv_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
}

void WorkerPool::start() {
  for (int i = 0; i < opt_.workers; ++i) threads_.emplace_back([this, i] { loop(i); });
}

void WorkerPool::notify() {
  {
    std::lock_guard lock(mu_);
    ++wake_;
  }
  cv_.notify_all();
}

bool WorkerPool::cancel(const std::string& id) {
  std::lock_guard lock(mu_);
  auto it = running_.find(id);
  if (it == running_.end()) return false;
  it->second->cancel = true;
  return true;
}

void WorkerPool::drain(double seconds) {
  std::unique_lock lock(mu_);
  stopping_ = true;
  cv_.notify_all();
  auto done = [&] { return running_.empty() || stop_now_; };
  if (seconds < 0) cv_.wait(lock, done);
  else cv_.wait_until(lock, std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds), done);
  for (auto& [id, r] : running_) {
    r->requeue = true;
    r->cancel = true;
  }
  lock.unlock();
  cv_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

void WorkerPool::stop_now() {
  {
    std::lock_guard lock(mu_);
    stop_now_ = true;
  }
  cv_.notify_all();
}

double WorkerPool::cell_steps_total() const {
  std::lock_guard lock(mu_);
  double s = finished_cell_steps_;
  for (const auto& [id, r] : running_) s += r->cell_steps;
  return s;
}

double WorkerPool::cell_steps_per_second() const {
  std::lock_guard lock(mu_);
  double s = 0;
  for (const auto& [id, r] : running_)
    if (r->wall > 0) s += r->cell_steps / r->wall;
  return s;
}

void WorkerPool::loop(int index) {
  std::uint64_t seen = 0;
  while (true) {
    {
      std::unique_lock lock(mu_);
      if (stopping_) return;
    }
    std::optional<JobRecord> job;
    try {
      job = store_.claim_next();
    } catch (const std::exception& e) {
      log_("worker " + std::to_string(index) + ": job store error: " + e.what());
    }
    if (job) {
      run_one(*job);
      continue;
    }
    std::unique_lock lock(mu_);
    // Sleep until a submission (or a timeout, in case a notification raced the claim).
    cv_.wait_for(lock, std::chrono::seconds(2), [&] { return stopping_ || wake_ != seen; });
    seen = wake_;
  }
}

namespace {

class Reporter : public api::JobReporter {
 public:
  Reporter(JobStore& store, EventHub& hub, std::string id, double flush_seconds, std::atomic<bool>& cancel,
           std::atomic<bool>& requeue, std::function<void(double, double)> on_rate,
           std::function<void(const std::string&)> on_snapshot,
           std::function<void(const std::string&, int)> on_resumed, Logger log)
      : store_(store), hub_(hub), id_(std::move(id)), flush_seconds_(flush_seconds), cancel_(cancel), requeue_(requeue),
        on_rate_(std::move(on_rate)), on_snapshot_(std::move(on_snapshot)), on_resumed_(std::move(on_resumed)),
        log_(std::move(log)),
        last_flush_(now_seconds()) {}

  void snapshot(const std::string& file) override { on_snapshot_(file); }

  void progress(const json& p) override {
    json detail = p;
    const double percent = 100.0 * p.value("fraction", 0.0);
    detail["percent"] = percent;
    hub_.publish(id_, "progress", detail);
    latest_progress_ = detail;
    on_rate_(p.value("cell_steps", 0.0), p.value("wall_seconds", 0.0));
    maybe_flush();
  }
  void metrics(const json& m) override {
    ++n_;
    hub_.publish(id_, "metrics", m, n_);
    pending_.push_back(m);
    maybe_flush();
  }
  // The daemon stopping (drain) suspends the run: it takes a checkpoint and is re-queued.
  bool cancel_requested() override {
    return cancel_.load(std::memory_order_relaxed) && !requeue_.load(std::memory_order_relaxed);
  }
  bool suspend_requested() override { return requeue_.load(std::memory_order_relaxed); }
  void checkpoint(const json& c) override {
    flush();  // the metrics up to the checkpoint first
    store_.set_checkpoint(id_, c);
    hub_.publish(id_, "checkpoint", c);
  }
  void resumed(const json& c, const std::vector<json>& samples, const std::string& file, int frames) override {
    on_resumed_(file, frames);
    pending_.clear();
    store_.replace_metrics(id_, samples);
    store_.set_checkpoint(id_, c);
    n_ = static_cast<std::int64_t>(samples.size());
    log_("job " + id_ + ": resumed from its checkpoint at step " + std::to_string(c.value("step", 0)) + " (t = " +
         std::to_string(c.value("time", 0.0)) + " h), " + std::to_string(samples.size()) + " metrics samples kept");
  }
  void note(const std::string& n) override { log_("job " + id_ + ": " + n); }

  void flush() {
    store_.append_metrics(id_, pending_);
    pending_.clear();
    if (!latest_progress_.is_null())
      store_.set_progress(id_, latest_progress_.value("percent", 0.0), latest_progress_);
    last_flush_ = now_seconds();
  }

 private:
  void maybe_flush() {
    // Batched: one transaction per flush interval, however small the metrics interval.
    if (now_seconds() - last_flush_ >= flush_seconds_ || pending_.size() >= 256) flush();
  }
  JobStore& store_;
  EventHub& hub_;
  std::string id_;
  double flush_seconds_;
  std::atomic<bool>& cancel_;
  std::atomic<bool>& requeue_;
  std::function<void(double, double)> on_rate_;
  std::function<void(const std::string&)> on_snapshot_;
  std::function<void(const std::string&, int)> on_resumed_;
  Logger log_;
  double last_flush_;
  std::int64_t n_ = 0;
  std::vector<json> pending_;
  json latest_progress_;
};

}  // namespace

std::string WorkerPool::live_file(const std::string& id, int* frames) const {
  std::lock_guard lock(mu_);
  auto it = running_.find(id);
  if (frames) *frames = it == running_.end() ? 0 : it->second->live_frames;
  return it == running_.end() ? std::string() : it->second->live_file;
}

void WorkerPool::run_one(const JobRecord& job) {
  auto state = std::make_shared<Running>();
  {
    std::lock_guard lock(mu_);
    running_[job.id] = state;
    if (stopping_) state->requeue = state->cancel = true;  // claimed while the pool was draining
  }
  ++busy_;
  try {
    // A DELETE that reached the store after the claim but before the registration above.
    if (auto now = store_.get(job.id); now && now->cancel_requested) state->cancel = true;
    log_("job " + job.id + " " + job.process + ": accepted -> running (attempt " + std::to_string(job.attempts) + ")");
    hub_.publish(job.id, "status", status_json_(job));
  } catch (const std::exception& e) {
    log_("job " + job.id + ": job store error at start: " + e.what());
  }

  const std::string dir = job_dir(opt_.data_dir, job.id);
  const std::string result = (fs::path(dir) / "result.h5").string();
  std::string status, message;
  double cell_steps = 0;
  try {
    fs::create_directories(dir);
    Reporter rep(store_, hub_, job.id, opt_.store_flush_seconds, state->cancel, state->requeue,
                 [&](double cs, double wall) {
                   std::lock_guard lock(mu_);
                   state->cell_steps = cs;
                   state->wall = wall;
                 },
                 [&](const std::string& file) {
                   std::lock_guard lock(mu_);
                   state->live_file = file;
                   ++state->live_frames;
                 },
                 [&](const std::string& file, int frames) {  // a resumed run's rebuilt file
                   std::lock_guard lock(mu_);
                   state->live_file = frames > 0 ? file : std::string();
                   state->live_frames = frames;
                 },
                 log_);
    api::JobOutcome o;
    if (job.parent.empty()) {
      const api::ResolvedSpec spec = api::resolve_spec(job.spec_given, job.process, opt_.limits);
      o = api::run_job(spec, result, rep, opt_.threads_per_job);
    } else {
      // A continuation: from the parent's result, under the stop it was given.
      const std::string parent = (fs::path(job_dir(opt_.data_dir, job.parent)) / "result.h5").string();
      if (!fs::exists(parent)) throw std::runtime_error("the parent job's result " + job.parent + " is gone (dismissed?)");
      const api::ResolvedSpec spec = api::continuation_spec(parent, job.spec_given.at("stop"), opt_.limits);
      o = api::continue_job(parent, job.parent, spec, result, rep, opt_.threads_per_job);
    }
    rep.flush();
    cell_steps = state->cell_steps;
    if (o.status == "successful" || o.status == "unstable" || o.status == "limit_reached") {
      final_status_of(o.status, o.message, status, message);
    } else if (o.status == "suspended") {
      status = kAccepted;
      message = "re-queued: the daemon stopped while it ran; it resumes from its checkpoint";
    } else {
      status = state->requeue ? kAccepted : kDismissed;
      message = state->requeue ? "re-queued: the daemon stopped while it ran"
                               : "dismissed: " + o.message + "; partial result kept";
    }
  } catch (const std::exception& e) {
    // The partial result file is gone (the writer removes its temporary file), so a full disk
    // has room again for this record.
    const std::string what = e.what();
    const bool full = what.find("No space left") != std::string::npos || what.find("Disk quota") != std::string::npos ||
                      dynamic_cast<const StoreFull*>(&e) != nullptr;
    status = kFailed;
    message = (full ? "disk full: " : "internal error: ") + what;
  }

  // Recorded in the store, retried: a job must not stay "running" because of one failed write
  // (if every attempt fails, the next start-up re-queues it).
  for (int attempt = 0; attempt < 5; ++attempt) {
    try {
      if (status == kAccepted) {
        // Stopped by the drain: re-queued, unless its owner had asked for it to be dismissed.
        const auto now = store_.get(job.id);
        if (now && now->cancel_requested) {
          status = kDismissed;
          message = "dismissed: cancelled while the daemon stopped; partial result kept";
        }
      }
      if (status == kAccepted) {
        // The work folder (result.h5.partial: checkpoint, journal) stays for the next attempt.
        std::error_code ec;
        fs::remove(result, ec);
        store_.requeue(job.id, message);
      } else {
        if (fs::exists(result)) store_.set_result_file(job.id, result);
        if (status == kSuccessful && state->cancel && !state->requeue) {
          status = kDismissed;
          message = "dismissed: finished before the cancel took effect; result kept";
        }
        store_.finish(job.id, status, message);
      }
      break;
    } catch (const std::exception& e) {
      log_("job " + job.id + ": job store error at the end of the run (attempt " + std::to_string(attempt + 1) +
           "): " + e.what());
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  log_("job " + job.id + ": running -> " + status + " (" + message + ")");
  try {
    if (auto rec = store_.get(job.id)) {
      if (status == kAccepted) hub_.publish(job.id, "status", status_json_(*rec));
      else hub_.close(job.id, status_json_(*rec));
    }
  } catch (const std::exception& e) {
    log_("job " + job.id + ": job store error: " + e.what());
  }
  {
    std::lock_guard lock(mu_);
    finished_cell_steps_ += cell_steps;
    running_.erase(job.id);
  }
  --busy_;
  cv_.notify_all();
}

}  // namespace colony::server
