#include "server/slurm_executor.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "server/subprocess.hpp"

namespace colony::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Single quotes for sh: 'it'\''s'.
std::string sh_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string first_line(const std::string& s) {
  std::string l = s.substr(0, s.find('\n'));
  while (!l.empty() && (l.back() == '\r' || l.back() == ' ')) l.pop_back();
  return l;
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s.size() > 500 ? s.substr(0, 500) + "..." : s;
}

bool slurm_terminal(const std::string& state) {
  static const char* const t[] = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "PREEMPTED",
                                  "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE", "SPECIAL_EXIT", "REVOKED"};
  for (const char* x : t)
    if (state.rfind(x, 0) == 0) return true;
  return false;
}

bool slurm_pending(const std::string& state) {
  return state == "PENDING" || state == "REQUEUED" || state == "REQUEUE_HOLD" || state == "REQUEUE_FED" ||
         state == "CONFIGURING" || state == "RESV_DEL_HOLD";
}

}  // namespace

SlurmExecutor::SlurmExecutor(JobStore& store, EventHub& hub, SlurmOptions opt, StatusJson status_json, Logger log)
    : store_(store), hub_(hub), opt_(std::move(opt)), status_json_(std::move(status_json)), log_(std::move(log)) {}

SlurmExecutor::~SlurmExecutor() { drain(0); }

void SlurmExecutor::start() {
  // Re-attach: every job the store says is in Slurm is followed again from its report's start.
  for (const auto& r : store_.handed_on("slurm:")) {
    std::string slurm_id = r.executor_ref.substr(6);
    if (slurm_id.empty()) {
      // The daemon stopped while it submitted this one: it is in Slurm if sbatch got that far.
      slurm_id = find_submitted(r.id);
      if (slurm_id.empty()) {
        store_.set_external(r.id, "", kAccepted, "queued (its submission to Slurm was interrupted)");
        log_("job " + r.id + ": not in Slurm; queued to be submitted again");
        continue;
      }
      store_.set_external(r.id, "slurm:" + slurm_id, kAccepted, "queued in Slurm as job " + slurm_id + " (found again by name)");
      log_("job " + r.id + ": its Slurm job " + slurm_id + " found again by name");
    }
    auto t = std::make_shared<Tracked>();
    t->id = r.id;
    t->slurm_id = slurm_id;
    t->replaying = true;
    t->started = r.status == kRunning;
    tracked_[r.id] = t;
    log_("job " + r.id + ": following Slurm job " + t->slurm_id + " again (" + r.status + ")");
  }
  thread_ = std::thread([this] { loop(); });
}

void SlurmExecutor::notify() {
  {
    std::lock_guard lock(mu_);
    ++wake_;
  }
  cv_.notify_all();
}

bool SlurmExecutor::cancel(const std::string& id) {
  std::string slurm_id;
  {
    std::lock_guard lock(mu_);
    auto it = tracked_.find(id);
    if (it == tracked_.end()) return false;
    it->second->cancel_sent = true;
    slurm_id = it->second->slurm_id;
  }
  // SIGTERM to the run (Slurm's default): it takes a checkpoint and stops; the job is then
  // dismissed when Slurm no longer lists it.
  const CommandResult r = run_command({"scancel", slurm_id}, 30);
  if (r.exit_code != 0) log_("job " + id + ": scancel " + slurm_id + " failed: " + trimmed(r.err));
  else log_("job " + id + ": scancel " + slurm_id);
  notify();
  return true;
}

std::string SlurmExecutor::job_name(const std::string& id) { return "colony-" + id; }

std::string SlurmExecutor::find_submitted(const std::string& id) const {
  const CommandResult r = run_command({"squeue", "-h", "-n", job_name(id), "-o", "%i"}, 30);
  if (r.exit_code != 0) return {};
  std::istringstream in(r.out);
  std::string first;
  in >> first;
  return first.find_first_not_of("0123456789_") == std::string::npos ? first : std::string();
}

void SlurmExecutor::cancel_many(const std::vector<std::string>& ids) {
  // One scancel for them all (a sweep's runs), in chunks a command line holds.
  std::vector<std::string> slurm_ids;
  {
    std::lock_guard lock(mu_);
    for (const auto& id : ids) {
      auto it = tracked_.find(id);
      if (it == tracked_.end()) continue;
      it->second->cancel_sent = true;
      slurm_ids.push_back(it->second->slurm_id);
    }
  }
  for (std::size_t from = 0; from < slurm_ids.size(); from += 200) {
    std::vector<std::string> argv = {"scancel"};
    argv.insert(argv.end(), slurm_ids.begin() + static_cast<long>(from),
                slurm_ids.begin() + static_cast<long>(std::min(slurm_ids.size(), from + 200)));
    const CommandResult r = run_command(argv, 30);
    if (r.exit_code != 0) log_("scancel of " + std::to_string(argv.size() - 1) + " jobs failed: " + trimmed(r.err));
  }
  if (!slurm_ids.empty()) log_("scancel of " + std::to_string(slurm_ids.size()) + " Slurm jobs");
  notify();
}

void SlurmExecutor::drain(double) {
  {
    std::lock_guard lock(mu_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

int SlurmExecutor::busy() const {
  std::lock_guard lock(mu_);
  int n = 0;
  for (const auto& [id, t] : tracked_) n += t->running.load();
  return n;
}

double SlurmExecutor::cell_steps_total() const {
  std::lock_guard lock(mu_);
  double s = finished_cell_steps_;
  for (const auto& [id, t] : tracked_) s += t->cell_steps;
  return s;
}

double SlurmExecutor::cell_steps_per_second() const {
  std::lock_guard lock(mu_);
  double s = 0;
  for (const auto& [id, t] : tracked_)
    if (t->wall > 0 && t->running) s += t->cell_steps / t->wall;
  return s;
}

std::string SlurmExecutor::batch_script(const JobRecord& job) const {
  const std::string dir = WorkerPool::job_dir(opt_.data_dir, job.id);
  std::ostringstream s;
  s << "#!/bin/sh\n"
    << "# colonyd job " << job.id << " (" << job.process << "). Slurm may run this again (requeue):\n"
    << "# colony run resumes from the checkpoint in result.h5.partial/ by itself.\n"
    << "cd " << sh_quote(dir) << " || exit 1\n";
  std::string limits = " --max-cells " + std::to_string(opt_.limits.cells);
  if (opt_.limits.wall_seconds) limits += " --max-wall-seconds " + std::to_string(*opt_.limits.wall_seconds);
  if (opt_.limits.result_bytes) limits += " --max-result-bytes " + std::to_string(*opt_.limits.result_bytes);
  // exec: the run is the batch step's process, so Slurm's SIGTERM (scancel, requeue,
  // preemption, the time limit) reaches it and it stops with a checkpoint.
  if (job.parent.empty()) {
    s << "exec " << sh_quote(opt_.colony) << " run spec.json -o result.h5 --threads " << opt_.threads_per_job
      << " --quiet --report report.jsonl" << limits << "\n";
  } else {
    const std::string parent = (fs::path(WorkerPool::job_dir(opt_.data_dir, job.parent)) / "result.h5").string();
    s << "exec " << sh_quote(opt_.colony) << " continue " << sh_quote(parent) << " --stop "
      << sh_quote(job.spec_given.at("stop").dump()) << " --parent-job " << sh_quote(job.parent)
      << " -o result.h5 --threads " << opt_.threads_per_job << " --quiet --report report.jsonl" << limits << "\n";
  }
  return s.str();
}

bool SlurmExecutor::submit(const JobRecord& job) {
  const fs::path dir = WorkerPool::job_dir(opt_.data_dir, job.id);
  std::error_code ec;
  fs::create_directories(dir, ec);
  // A fresh submission starts a fresh report (a resubmitted job's run still resumes from its
  // checkpoint: that lives in result.h5.partial/).
  fs::remove(dir / "report.jsonl", ec);
  {
    std::ofstream spec(dir / "spec.json");
    spec << job.spec_given.dump(2) << "\n";
    std::ofstream sh(dir / "job.sh");
    sh << batch_script(job);
    if (!spec || !sh) {
      store_.finish(job.id, kFailed, "cannot write the job's files in " + dir.string());
      return false;
    }
  }
  fs::permissions(dir / "job.sh", fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add, ec);
  std::vector<std::string> argv = {"sbatch", "--parsable", "--job-name", job_name(job.id),
                                   "--chdir", dir.string(), "--output", "slurm-%j.out",
                                   "--open-mode", "append", "--requeue", "--ntasks", "1",
                                   "--cpus-per-task", std::to_string(opt_.threads_per_job),
                                   "--comment", "colonyd job " + job.id};
  if (!opt_.partition.empty()) argv.insert(argv.end(), {"--partition", opt_.partition});
  if (!opt_.account.empty()) argv.insert(argv.end(), {"--account", opt_.account});
  if (!opt_.time.empty()) argv.insert(argv.end(), {"--time", opt_.time});
  argv.insert(argv.end(), opt_.extra.begin(), opt_.extra.end());
  argv.push_back((dir / "job.sh").string());
  const CommandResult r = run_command(argv, 60);
  std::string id = first_line(r.out).substr(0, first_line(r.out).find(';'));
  const bool ok = r.exit_code == 0 && !id.empty() && id.find_first_not_of("0123456789_") == std::string::npos;
  // sbatch killed at its time limit may have been accepted all the same: look for the job by
  // its name before submitting it again.
  if (!ok && r.timed_out) id = find_submitted(job.id);
  if (!ok && id.empty()) {
    const std::string why = r.timed_out ? "sbatch did not answer in 60 s" : "sbatch: " + trimmed(r.err.empty() ? r.out : r.err);
    // The controller out of reach is the cluster's trouble, not the job's: everything waits.
    const bool outage = r.timed_out || why.find("Unable to contact") != std::string::npos ||
                        why.find("Socket timed out") != std::string::npos || why.find("Connection refused") != std::string::npos;
    if (outage) {
      store_.requeue(job.id, "waiting: Slurm does not answer (" + why + ")");
      log_("job " + job.id + ": " + why + "; submissions wait 10 s");
      pause_submissions_until_ = now_seconds() + 10;
      return false;
    }
    const int failures = ++submit_failures_[job.id];
    if (failures >= 3) {
      store_.finish(job.id, kFailed, "failed: could not submit to Slurm (3 tries): " + why);
      if (auto rec = store_.get(job.id)) hub_.close(job.id, status_json_(*rec));
      submit_failures_.erase(job.id);
    } else {
      store_.requeue(job.id, "waiting: " + why + " (tried " + std::to_string(failures) + " of 3 times)");
    }
    log_("job " + job.id + ": " + why);
    pause_submissions_until_ = now_seconds() + 5;
    return false;
  }
  submit_failures_.erase(job.id);
  // Followed from here on, before the store is told: a DELETE from now on finds it (and one
  // that came while sbatch ran is seen below).
  auto t = std::make_shared<Tracked>();
  t->id = job.id;
  t->slurm_id = id;
  {
    std::lock_guard lock(mu_);
    tracked_[job.id] = t;
  }
  try {
    store_.set_external(job.id, "slurm:" + id, kAccepted, "queued in Slurm as job " + id);
  } catch (const std::exception& e) {
    // The store cannot record it: the Slurm job must not run unrecorded (and be submitted twice).
    log_("job " + job.id + ": the store cannot record Slurm job " + id + " (" + e.what() + "): scancel");
    run_command({"scancel", id}, 30);
    std::lock_guard lock(mu_);
    tracked_.erase(job.id);
    throw;
  }
  log_("job " + job.id + " " + job.process + ": submitted to Slurm as job " + id);
  if (auto rec = store_.get(job.id)) {
    // A DELETE while sbatch ran (it dismissed the waiting job, or asked for its cancel).
    if (rec->cancel_requested || is_final_status(rec->status)) cancel(job.id);
    hub_.publish(job.id, "status", status_json_(*rec));
  }
  return true;
}

void SlurmExecutor::submit_some() {
  while (true) {
    {
      std::lock_guard lock(mu_);
      if (stopping_ || static_cast<int>(tracked_.size()) >= opt_.max_submitted) return;
    }
    if (now_seconds() < pause_submissions_until_) return;
    std::optional<JobRecord> job;
    try {
      job = store_.claim_next("slurm:");
    } catch (const std::exception& e) {
      log_(std::string("slurm executor: job store error: ") + e.what());
      return;
    }
    if (!job) return;
    try {
      if (!submit(*job)) return;
    } catch (const std::exception& e) {
      log_("job " + job->id + ": cannot submit: " + e.what());
      try {
        if (++submit_failures_[job->id] >= 3) {
          store_.finish(job->id, kFailed, std::string("failed: could not submit to Slurm (3 tries): ") + e.what());
          submit_failures_.erase(job->id);
        } else {
          store_.requeue(job->id, std::string("waiting: ") + e.what());
        }
      } catch (const std::exception& e2) {
        log_("job " + job->id + ": job store error: " + e2.what());
      }
      pause_submissions_until_ = now_seconds() + 5;
      return;
    }
  }
}

void SlurmExecutor::poll_slurm() {
  std::vector<std::shared_ptr<Tracked>> all;
  {
    std::lock_guard lock(mu_);
    for (auto& [id, t] : tracked_) all.push_back(t);
  }
  if (all.empty()) return;
  // The reports first, then squeue: what squeue says is then no older than the lines read (a
  // run's "start" line read after an older squeue's PENDING would look like a requeue).
  for (auto& t : all) read_report(*t);
  // One squeue for every job this daemon follows (in chunks: a command line has a limit).
  std::map<std::string, std::pair<std::string, std::string>> state;  // slurm id -> state, reason
  bool answered = true;
  for (std::size_t from = 0; from < all.size(); from += 200) {
    std::string ids;
    for (std::size_t k = from; k < std::min(all.size(), from + 200); ++k) ids += (ids.empty() ? "" : ",") + all[k]->slurm_id;
    const CommandResult r = run_command({"squeue", "-h", "-j", ids, "-o", "%i|%T|%r|%N"}, 30);
    // squeue answers 1 ("Invalid job id") when it knows none of the ids: all forgotten.
    if (r.exit_code != 0 && r.err.find("nvalid job id") == std::string::npos) {
      answered = false;
      log_("slurm executor: squeue failed (" + trimmed(r.err) + "); the jobs' states are kept until it answers");
      break;
    }
    std::istringstream in(r.out);
    std::string line;
    while (std::getline(in, line)) {
      const auto a = line.find('|'), b = line.find('|', a + 1), c = line.find('|', b + 1);
      if (a == std::string::npos || b == std::string::npos) continue;
      state[line.substr(0, a)] = {line.substr(a + 1, b - a - 1), c == std::string::npos ? "" : line.substr(b + 1, c - b - 1)};
    }
  }
  for (auto& t : all) {
    if (t->ended || !answered) continue;
    const auto it = state.find(t->slurm_id);
    const std::string st = it == state.end() ? "gone" : it->second.first;
    const std::string reason = it == state.end() ? "" : it->second.second;
    if (st != t->slurm_state) {
      if (slurm_pending(st) && t->slurm_state != "") {
        t->running = false;
        // Requeued (preempted, a node failure, scontrol requeue): it will start again.
        store_.set_external(t->id, "slurm:" + t->slurm_id, kAccepted,
                            "queued in Slurm again as job " + t->slurm_id + " (" + st + (reason.empty() || reason == "None" ? "" : ", " + reason) +
                                "); it resumes from its checkpoint");
        if (auto rec = store_.get(t->id)) hub_.publish(t->id, "status", status_json_(*rec));
        log_("job " + t->id + ": Slurm job " + t->slurm_id + " " + st + " " + reason);
      }
      t->slurm_state = st;
    }
    if (st == "gone" || slurm_terminal(st)) {
      // Give the report file a moment (a shared filesystem's attribute cache) before deciding,
      // and Slurm its own requeue of a job a node failure or a preemption ended.
      const int patience = st == "NODE_FAIL" || st == "PREEMPTED" ? 30 : 3;
      if (++t->gone_polls < patience) continue;
      read_report(*t);
      if (t->ended) continue;
      if (t->cancel_sent) {
        finish(*t, kDismissed, "dismissed: cancelled (scancel of Slurm job " + t->slurm_id + ")");
        continue;
      }
      std::shared_ptr<Tracked> keep = t;
      {
        std::lock_guard lock(mu_);
        tracked_.erase(t->id);
        finished_cell_steps_ += t->cell_steps;
      }
      // What the batch job printed last says why (a missing program, a node's error).
      std::string tail;
      {
        std::ifstream out(fs::path(WorkerPool::job_dir(opt_.data_dir, t->id)) / ("slurm-" + t->slurm_id + ".out"));
        std::string line, last;
        while (std::getline(out, line))
          if (!line.empty()) last = line;
        if (!last.empty()) tail = "; its output ends: " + trimmed(last);
      }
      const std::string why = "Slurm job " + t->slurm_id + " ended (" + (st == "gone" ? "no longer listed" : st) +
                              ") before its run did" + tail;
      const bool again = store_.requeue_lost(t->id, why + "; submitted again, it resumes from its checkpoint");
      log_("job " + t->id + ": " + (again ? "re-queued: " : "failed: ") + why);
      if (auto rec = store_.get(t->id)) {
        if (again) hub_.publish(t->id, "status", status_json_(*rec));
        else hub_.close(t->id, status_json_(*rec));
      }
    } else {
      t->gone_polls = 0;
    }
  }
}

void SlurmExecutor::read_report(Tracked& t) {
  const fs::path file = fs::path(WorkerPool::job_dir(opt_.data_dir, t.id)) / "report.jsonl";
  std::ifstream in(file, std::ios::binary);
  if (!in) return;
  in.seekg(static_cast<std::streamoff>(t.offset));
  std::string chunk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t used = 0;
  while (true) {
    const auto nl = chunk.find('\n', used);
    if (nl == std::string::npos) break;  // a line still being written
    const std::string line = chunk.substr(used, nl - used);
    used = nl + 1;
    json parsed;
    try {
      parsed = json::parse(line);
    } catch (const json::exception& e) {
      log_("job " + t.id + ": a line of its report is not JSON (" + e.what() + "): skipped");
      continue;
    }
    try {
      handle_line(t, parsed);
    } catch (const std::exception& e) {
      // The store failed (a full disk): this line is handled again at the next poll.
      log_("job " + t.id + ": cannot record its report (" + e.what() + "); tried again");
      used = nl + 1 - (line.size() + 1);
      break;
    }
    if (t.ended) break;
  }
  t.offset += used;
  if (used == chunk.size() || t.ended) t.replaying = false;
  if (!t.ended && now_seconds() - t.last_flush >= opt_.store_flush_seconds) flush(t);
}

void SlurmExecutor::flush(Tracked& t) {
  store_.append_metrics(t.id, t.pending);
  t.pending.clear();
  if (!t.progress.is_null()) store_.set_progress(t.id, t.progress.value("percent", 0.0), t.progress);
  t.progress = json();
  t.last_flush = now_seconds();
}

void SlurmExecutor::handle_line(Tracked& t, const json& l) {
  const std::string ev = l.value("event", "");
  if (ev == "start") {
    // An attempt (the first, or Slurm running the job again): what the store holds of the run
    // restarts from what this attempt reports.
    t.pending.clear();
    t.samples = 0;
    store_.replace_metrics(t.id, {});
    if (t.started && !t.replaying) store_.add_attempt(t.id);
    t.started = true;
    t.running = true;
    t.slurm_state = "RUNNING";
    const std::string host = l.value("host", "");
    store_.set_external(t.id, "slurm:" + t.slurm_id, kRunning, "running in Slurm job " + t.slurm_id + (host.empty() ? "" : " on " + host));
    if (auto rec = store_.get(t.id)) hub_.publish(t.id, "status", status_json_(*rec));
  } else if (ev == "progress") {
    json p = l.value("progress", json::object());
    p["percent"] = 100.0 * p.value("fraction", 0.0);
    t.cell_steps = p.value("cell_steps", 0.0);
    t.wall = p.value("wall_seconds", 0.0);
    t.progress = p;
    if (!t.replaying) hub_.publish(t.id, "progress", p);
  } else if (ev == "metrics") {
    const json m = l.value("sample", json::object());
    ++t.samples;
    t.pending.push_back(m);
    if (!t.replaying) hub_.publish(t.id, "metrics", m, t.samples);
    if (t.pending.size() >= 256) flush(t);
  } else if (ev == "checkpoint") {
    flush(t);
    store_.set_checkpoint(t.id, l.value("checkpoint", json::object()));
    if (!t.replaying) hub_.publish(t.id, "checkpoint", l.value("checkpoint", json::object()));
  } else if (ev == "resumed") {
    t.pending.clear();
    std::vector<json> samples = l.value("samples", std::vector<json>{});
    t.samples = static_cast<std::int64_t>(samples.size());
    store_.replace_metrics(t.id, samples);
    store_.set_checkpoint(t.id, l.value("checkpoint", json::object()));
    log_("job " + t.id + ": resumed from its checkpoint at step " + std::to_string(l["checkpoint"].value("step", 0)) +
         " in Slurm job " + t.slurm_id);
  } else if (ev == "note") {
    log_("job " + t.id + ": " + l.value("note", ""));
  } else if (ev == "end") {
    const std::string status = l.value("status", ""), message = l.value("message", "");
    if (status == "suspended") {
      // SIGTERM: Slurm requeues it (preemption, requeue) or it was cancelled. Nothing final.
      flush(t);
      if (t.cancel_sent) finish(t, kDismissed, "dismissed: cancelled (scancel of Slurm job " + t.slurm_id + "); checkpoint removed");
      return;
    }
    flush(t);
    std::string st, msg;
    if (status == "error") {
      st = kFailed;
      msg = "internal error: " + message;
    } else {
      final_status_of(status, message, st, msg);
    }
    if (t.cancel_sent && st == kSuccessful) {
      st = kDismissed;
      msg = "dismissed: finished before the cancel took effect; result kept";
    }
    finish(t, st, msg);
  }
}

void SlurmExecutor::finish(Tracked& t, const std::string& status, const std::string& message) {
  t.ended = true;
  t.running = false;
  const fs::path dir = WorkerPool::job_dir(opt_.data_dir, t.id);
  std::error_code ec;
  if (fs::exists(dir / "result.h5")) store_.set_result_file(t.id, (dir / "result.h5").string());
  if (status == kDismissed) fs::remove_all(dir / "result.h5.partial", ec);
  store_.finish(t.id, status, message);
  log_("job " + t.id + ": Slurm job " + t.slurm_id + " -> " + status + " (" + message + ")");
  if (auto rec = store_.get(t.id)) hub_.close(t.id, status_json_(*rec));
  std::lock_guard lock(mu_);
  finished_cell_steps_ += t.cell_steps;
  tracked_.erase(t.id);
}

void SlurmExecutor::loop() {
  // Cancels asked for before a restart: sent again now.
  for (const auto& r : store_.handed_on("slurm:"))
    if (r.cancel_requested) cancel(r.id);
  std::uint64_t seen = 0;
  while (true) {
    try {
      submit_some();
      poll_slurm();
    } catch (const std::exception& e) {
      log_(std::string("slurm executor: ") + e.what());
    }
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::duration<double>(opt_.poll_seconds), [&] { return stopping_ || wake_ != seen; });
    seen = wake_;
    if (stopping_) return;
  }
}

}  // namespace colony::server
