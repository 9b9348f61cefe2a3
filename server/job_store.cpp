#include "server/job_store.hpp"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <random>

#include <sqlite3.h>

namespace colony::server {

using nlohmann::json;

bool is_final_status(const std::string& s) {
  return s == kSuccessful || s == kFailed || s == kDismissed;
}
bool is_known_status(const std::string& s) {
  return s == kAccepted || s == kRunning || is_final_status(s);
}

std::string utc_now_rfc3339() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1,
                tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return buf;
}

namespace {

std::string new_job_id() {
  // 128 bits from the kernel's CSPRNG (std::random_device reads getrandom / /dev/urandom).
  std::random_device rd;
  static const char* hex = "0123456789abcdef";
  std::string id;
  for (int w = 0; w < 4; ++w) {
    std::uint32_t v = rd();
    for (int k = 0; k < 8; ++k) { id.push_back(hex[v & 15u]); v >>= 4; }
  }
  return id;
}

// A prepared statement with typed binding; finalised on scope exit.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) != SQLITE_OK)
      throw StoreError(std::string("sqlite prepare: ") + sqlite3_errmsg(db) + " in: " + sql);
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt& bind(int i, const std::string& v) { check(sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT)); return *this; }
  Stmt& bind(int i, std::int64_t v) { check(sqlite3_bind_int64(s_, i, v)); return *this; }
  Stmt& bind(int i, double v) { check(sqlite3_bind_double(s_, i, v)); return *this; }
  Stmt& bind_null(int i) { check(sqlite3_bind_null(s_, i)); return *this; }
  // true while a row is available
  bool step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    if (rc == SQLITE_FULL) throw StoreFull(std::string("the job store's disk is full: ") + sqlite3_errmsg(db_));
    throw StoreError(std::string("sqlite step: ") + sqlite3_errmsg(db_));
  }
  void reset() { sqlite3_reset(s_); sqlite3_clear_bindings(s_); }
  std::string text(int c) const {
    const unsigned char* p = sqlite3_column_text(s_, c);
    return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(s_, c)) : std::string();
  }
  std::int64_t integer(int c) const { return sqlite3_column_int64(s_, c); }
  double real(int c) const { return sqlite3_column_double(s_, c); }
  bool null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }

 private:
  void check(int rc) {
    if (rc != SQLITE_OK) throw StoreError(std::string("sqlite bind: ") + sqlite3_errmsg(db_));
  }
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back if an exception leaves the scope.
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) { run("BEGIN IMMEDIATE"); }
  ~Transaction() { if (!done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr); }
  void commit() { run("COMMIT"); done_ = true; }

 private:
  void run(const char* sql) {
    char* err = nullptr;
    if (const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err); rc != SQLITE_OK) {
      std::string m = err ? err : "?";
      sqlite3_free(err);
      if (rc == SQLITE_FULL) throw StoreFull(std::string("the job store's disk is full: ") + m);
      throw StoreError(std::string("sqlite ") + sql + ": " + m);
    }
  }
  sqlite3* db_;
  bool done_ = false;
};

constexpr const char* kColumns =
    "seq, id, process, spec_given, spec_resolved, status, message, progress, progress_detail, metrics, "
    "created, started, finished, updated, result_file, attempts, cancel_requested, checkpoint, parent, "
    "sweep, sweep_index, executor_ref";

// A sweep's resolved spec is small (its axes and counts, not its runs' specs) and the jobs page
// shows it: listed with the sweep.
constexpr const char* kListColumns =
    "seq, id, process, NULL, CASE WHEN process = 'sweep' THEN spec_resolved ELSE NULL END, status, message, progress, progress_detail, metrics, "
    "created, started, finished, updated, result_file, attempts, cancel_requested, checkpoint, parent, "
    "sweep, sweep_index, executor_ref";

JobRecord read_row(const Stmt& s) {
  JobRecord r;
  r.seq = s.integer(0);
  r.id = s.text(1);
  r.process = s.text(2);
  r.spec_given = s.null(3) ? json() : json::parse(s.text(3));
  r.spec_resolved = s.null(4) ? json() : json::parse(s.text(4));
  r.status = s.text(5);
  r.message = s.text(6);
  r.progress = s.real(7);
  r.progress_detail = s.null(8) ? json() : json::parse(s.text(8));
  r.metrics = s.null(9) ? json() : json::parse(s.text(9));
  r.created = s.text(10);
  r.started = s.text(11);
  r.finished = s.text(12);
  r.updated = s.text(13);
  r.result_file = s.text(14);
  r.attempts = static_cast<int>(s.integer(15));
  r.cancel_requested = s.integer(16) != 0;
  r.checkpoint = s.null(17) ? json() : json::parse(s.text(17));
  r.parent = s.text(18);
  r.sweep = s.text(19);
  r.sweep_index = static_cast<int>(s.integer(20));
  r.executor_ref = s.text(21);
  return r;
}

}  // namespace

JobStore::JobStore(const std::string& path) {
  if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    const std::string m = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    throw StoreError("cannot open job store " + path + ": " + m);
  }
  sqlite3_busy_timeout(db_, 5000);
  // WAL: readers never block the writer. synchronous = FULL: a job answered 201 survives a
  // power cut, not only a killed process (commits are few: submissions and batched updates).
  exec("PRAGMA journal_mode = WAL");
  exec("PRAGMA synchronous = FULL");
  exec("PRAGMA foreign_keys = ON");
  exec(
      "CREATE TABLE IF NOT EXISTS jobs ("
      " seq INTEGER PRIMARY KEY AUTOINCREMENT,"
      " id TEXT NOT NULL UNIQUE,"
      " process TEXT NOT NULL,"
      " spec_given TEXT NOT NULL,"
      " spec_resolved TEXT NOT NULL,"
      " status TEXT NOT NULL,"
      " message TEXT NOT NULL DEFAULT '',"
      " progress REAL NOT NULL DEFAULT 0,"
      " progress_detail TEXT,"
      " metrics TEXT,"
      " created TEXT NOT NULL,"
      " started TEXT NOT NULL DEFAULT '',"
      " finished TEXT NOT NULL DEFAULT '',"
      " updated TEXT NOT NULL,"
      " result_file TEXT NOT NULL DEFAULT '',"
      " attempts INTEGER NOT NULL DEFAULT 0,"
      " cancel_requested INTEGER NOT NULL DEFAULT 0)");
  exec("CREATE INDEX IF NOT EXISTS jobs_by_status ON jobs (status, seq)");
  // Times the daemon died while the job ran (a graceful drain does not count). Added after the
  // table: older stores get the column here.
  if (sqlite3_exec(db_, "SELECT interruptions FROM jobs LIMIT 0", nullptr, nullptr, nullptr) != SQLITE_OK)
    exec("ALTER TABLE jobs ADD COLUMN interruptions INTEGER NOT NULL DEFAULT 0");
  // The last checkpoint a worker reported (JSON: taken, step, time, attempt; NULL: none), and the
  // job a continuation goes on from ('' : none). Added later, like interruptions.
  if (sqlite3_exec(db_, "SELECT checkpoint FROM jobs LIMIT 0", nullptr, nullptr, nullptr) != SQLITE_OK)
    exec("ALTER TABLE jobs ADD COLUMN checkpoint TEXT");
  if (sqlite3_exec(db_, "SELECT parent FROM jobs LIMIT 0", nullptr, nullptr, nullptr) != SQLITE_OK)
    exec("ALTER TABLE jobs ADD COLUMN parent TEXT NOT NULL DEFAULT ''");
  // The sweep a run belongs to ('' : none) and its index there; the handle of the executor a
  // job was handed on to ('' : the local worker pool). Added later, like interruptions.
  if (sqlite3_exec(db_, "SELECT sweep FROM jobs LIMIT 0", nullptr, nullptr, nullptr) != SQLITE_OK) {
    exec("ALTER TABLE jobs ADD COLUMN sweep TEXT NOT NULL DEFAULT ''");
    exec("ALTER TABLE jobs ADD COLUMN sweep_index INTEGER NOT NULL DEFAULT -1");
  }
  if (sqlite3_exec(db_, "SELECT executor_ref FROM jobs LIMIT 0", nullptr, nullptr, nullptr) != SQLITE_OK)
    exec("ALTER TABLE jobs ADD COLUMN executor_ref TEXT NOT NULL DEFAULT ''");
  exec("CREATE INDEX IF NOT EXISTS jobs_by_sweep ON jobs (sweep, sweep_index)");
  exec(
      "CREATE TABLE IF NOT EXISTS job_metrics ("
      " job_seq INTEGER NOT NULL REFERENCES jobs(seq) ON DELETE CASCADE,"
      " n INTEGER NOT NULL,"
      " body TEXT NOT NULL,"
      " PRIMARY KEY (job_seq, n))");
  exec("PRAGMA user_version = 1");
}

JobStore::~JobStore() { sqlite3_close(db_); }

void JobStore::exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string m = err ? err : "?";
    sqlite3_free(err);
    throw StoreError(std::string("sqlite: ") + m + " in: " + sql);
  }
}

JobRecord JobStore::insert(const std::string& process, const json& given, const json& resolved,
                           std::int64_t max_queued, const std::string& parent) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  {
    Stmt q(db_, "SELECT COUNT(*) FROM jobs WHERE status = 'accepted' AND process != 'sweep'");
    q.step();
    if (q.integer(0) >= max_queued)
      throw QueueFull(std::to_string(q.integer(0)) + " jobs are queued (--max-queued " + std::to_string(max_queued) + ")");
  }
  const std::string id = new_job_id(), now = utc_now_rfc3339();
  {
    Stmt s(db_, "INSERT INTO jobs (id, process, spec_given, spec_resolved, status, message, created, updated, parent)"
                " VALUES (?, ?, ?, ?, 'accepted', 'queued', ?, ?, ?)");
    s.bind(1, id).bind(2, process).bind(3, given.dump()).bind(4, resolved.dump()).bind(5, now).bind(6, now).bind(7, parent);
    s.step();
  }
  tx.commit();
  JobRecord r;
  r.seq = sqlite3_last_insert_rowid(db_);
  r.id = id;
  r.process = process;
  r.spec_given = given;
  r.spec_resolved = resolved;
  r.status = kAccepted;
  r.message = "queued";
  r.created = r.updated = now;
  r.parent = parent;
  return r;
}

JobRecord JobStore::insert_sweep(const json& given, const json& resolved, const std::vector<NewChild>& children,
                                 std::int64_t max_queued) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  {
    Stmt q(db_, "SELECT COUNT(*) FROM jobs WHERE status = 'accepted' AND process != 'sweep'");
    q.step();
    if (q.integer(0) + static_cast<std::int64_t>(children.size()) > max_queued)
      throw QueueFull(std::to_string(q.integer(0)) + " jobs are queued and the sweep adds " + std::to_string(children.size()) +
                      " (--max-queued " + std::to_string(max_queued) + ")");
  }
  const std::string id = new_job_id(), now = utc_now_rfc3339();
  const std::string message = "queued: " + std::to_string(children.size()) + " runs";
  {
    Stmt s(db_, "INSERT INTO jobs (id, process, spec_given, spec_resolved, status, message, created, updated)"
                " VALUES (?, 'sweep', ?, ?, 'accepted', ?, ?, ?)");
    s.bind(1, id).bind(2, given.dump()).bind(3, resolved.dump()).bind(4, message).bind(5, now).bind(6, now);
    s.step();
  }
  JobRecord r;
  r.seq = sqlite3_last_insert_rowid(db_);
  {
    Stmt c(db_, "INSERT INTO jobs (id, process, spec_given, spec_resolved, status, message, created, updated, sweep, sweep_index)"
                " VALUES (?, ?, ?, ?, 'accepted', 'queued (a run of a sweep)', ?, ?, ?, ?)");
    for (std::size_t i = 0; i < children.size(); ++i) {
      c.bind(1, new_job_id()).bind(2, children[i].process).bind(3, children[i].given.dump()).bind(4, children[i].resolved.dump())
          .bind(5, now).bind(6, now).bind(7, id).bind(8, static_cast<std::int64_t>(i));
      c.step();
      c.reset();
    }
  }
  tx.commit();
  r.id = id;
  r.process = kSweepProcess;
  r.spec_given = given;
  r.spec_resolved = resolved;
  r.status = kAccepted;
  r.message = message;
  r.created = r.updated = now;
  return r;
}

std::vector<JobRecord> JobStore::sweep_children(const std::string& sweep_id) {
  std::lock_guard lock(mu_);
  Stmt s(db_, (std::string("SELECT ") + kListColumns + " FROM jobs WHERE sweep = ? ORDER BY sweep_index").c_str());
  s.bind(1, sweep_id);
  std::vector<JobRecord> out;
  while (s.step()) out.push_back(read_row(s));
  return out;
}

void JobStore::refresh_sweep_of_locked(const std::string& child_id) {
  std::string sweep;
  {
    Stmt q(db_, "SELECT sweep FROM jobs WHERE id = ?");
    q.bind(1, child_id);
    if (q.step()) sweep = q.text(0);
  }
  if (!sweep.empty()) refresh_sweep_locked(sweep);
}

void JobStore::refresh_sweep_locked(const std::string& sweep_id) {
  std::map<std::string, std::int64_t> n;
  std::int64_t total = 0;
  double progress = 0;
  std::string first_start, last_finish;
  {
    Stmt q(db_, "SELECT status, progress, started, finished FROM jobs WHERE sweep = ?");
    q.bind(1, sweep_id);
    while (q.step()) {
      const std::string st = q.text(0);
      ++n[st];
      ++total;
      progress += is_final_status(st) ? 100.0 : q.real(1);
      const std::string started = q.text(2), finished = q.text(3);
      if (!started.empty() && (first_start.empty() || started < first_start)) first_start = started;
      if (finished > last_finish) last_finish = finished;
    }
  }
  bool cancelled = false;
  std::string started_before;
  {
    Stmt q(db_, "SELECT cancel_requested, started FROM jobs WHERE id = ?");
    q.bind(1, sweep_id);
    if (!q.step()) return;
    cancelled = q.integer(0) != 0;
    started_before = q.text(1);
  }
  const std::int64_t done = n[kSuccessful] + n[kFailed] + n[kDismissed];
  std::string status;
  if (total == 0 || done == total) status = cancelled ? kDismissed : n[kSuccessful] > 0 ? kSuccessful : total == n[kDismissed] ? kDismissed : kFailed;
  else if (n[kAccepted] == total) status = kAccepted;
  else status = kRunning;
  // A failed run does not fail the sweep: its status says whether any run gave a result.
  std::string message = std::to_string(done) + " of " + std::to_string(total) + " runs finished: " +
                        std::to_string(n[kSuccessful]) + " successful, " + std::to_string(n[kFailed]) + " failed, " +
                        std::to_string(n[kDismissed]) + " dismissed; " + std::to_string(n[kRunning]) + " running, " +
                        std::to_string(n[kAccepted]) + " queued";
  if (cancelled && done < total) message = "cancel requested; " + message;
  const std::string now = utc_now_rfc3339();
  const std::string started = !started_before.empty() ? started_before : status == kAccepted ? "" : first_start.empty() ? now : first_start;
  Stmt u(db_, "UPDATE jobs SET status = ?, message = ?, progress = ?, started = ?, finished = ?, updated = ? WHERE id = ?");
  u.bind(1, status).bind(2, message).bind(3, total ? progress / static_cast<double>(total) : 100.0).bind(4, started)
      .bind(5, is_final_status(status) ? (last_finish.empty() ? now : last_finish) : std::string()).bind(6, now).bind(7, sweep_id);
  u.step();
}

void JobStore::set_external(const std::string& id, const std::string& ref, const std::string& status, const std::string& message) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  const std::string now = utc_now_rfc3339();
  Stmt s(db_, "UPDATE jobs SET executor_ref = ?, status = ?, message = ?, updated = ?,"
              " started = CASE WHEN ? = 'running' AND started = '' THEN ? ELSE started END WHERE id = ?"
              " AND status NOT IN ('successful', 'failed', 'dismissed')");
  s.bind(1, ref).bind(2, status).bind(3, message).bind(4, now).bind(5, status).bind(6, now).bind(7, id);
  s.step();
  refresh_sweep_of_locked(id);
  tx.commit();
}

std::vector<JobRecord> JobStore::handed_on(const std::string& prefix) {
  std::lock_guard lock(mu_);
  Stmt s(db_, (std::string("SELECT ") + kColumns +
               " FROM jobs WHERE status IN ('accepted', 'running') AND executor_ref != '' AND substr(executor_ref, 1, ?) = ?"
               " ORDER BY seq").c_str());
  s.bind(1, static_cast<std::int64_t>(prefix.size())).bind(2, prefix);
  std::vector<JobRecord> out;
  while (s.step()) out.push_back(read_row(s));
  return out;
}

bool JobStore::requeue_lost(const std::string& id, const std::string& message, int max_attempts) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  std::int64_t lost = 0;
  bool cancelled = false;
  {
    Stmt q(db_, "SELECT interruptions + 1, cancel_requested, status FROM jobs WHERE id = ?");
    q.bind(1, id);
    if (!q.step() || is_final_status(q.text(2))) return false;
    lost = q.integer(0);
    cancelled = q.integer(1) != 0;
  }
  const std::string now = utc_now_rfc3339();
  const bool again = lost < max_attempts && !cancelled;
  if (cancelled) {
    Stmt u(db_, "UPDATE jobs SET status = 'dismissed', message = 'dismissed: cancelled, and its run is gone', finished = ?,"
                " updated = ? WHERE id = ?");
    u.bind(1, now).bind(2, now).bind(3, id);
    u.step();
  } else if (again) {
    Stmt d(db_, "DELETE FROM job_metrics WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)");
    d.bind(1, id);
    d.step();
    Stmt u(db_, "UPDATE jobs SET status = 'accepted', message = ?, executor_ref = '', progress = 0, progress_detail = NULL,"
                " metrics = NULL, started = '', updated = ?, interruptions = interruptions + 1 WHERE id = ?");
    u.bind(1, "re-queued: " + message).bind(2, now).bind(3, id);
    u.step();
  } else {
    Stmt u(db_, "UPDATE jobs SET status = 'failed', message = ?, finished = ?, updated = ?, interruptions = interruptions + 1"
                " WHERE id = ?");
    u.bind(1, "failed: " + message + "; lost " + std::to_string(lost) + " times without a checkpoint in between, not re-queued again")
        .bind(2, now).bind(3, now).bind(4, id);
    u.step();
  }
  refresh_sweep_of_locked(id);
  tx.commit();
  return again;
}

void JobStore::add_attempt(const std::string& id) {
  std::lock_guard lock(mu_);
  Stmt s(db_, "UPDATE jobs SET attempts = attempts + 1, updated = ? WHERE id = ?");
  s.bind(1, utc_now_rfc3339()).bind(2, id);
  s.step();
}

void JobStore::set_checkpoint(const std::string& id, const json& checkpoint) {
  std::lock_guard lock(mu_);
  // A checkpoint is progress: the count of deaths that give up on the job starts again.
  Stmt s(db_, "UPDATE jobs SET checkpoint = ?, interruptions = 0, updated = ? WHERE id = ?");
  s.bind(1, checkpoint.dump()).bind(2, utc_now_rfc3339()).bind(3, id);
  s.step();
}

void JobStore::replace_metrics(const std::string& id, const std::vector<json>& samples) {
  {
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    Stmt d(db_, "DELETE FROM job_metrics WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)");
    d.bind(1, id);
    d.step();
    Stmt u(db_, "UPDATE jobs SET metrics = NULL WHERE id = ?");
    u.bind(1, id);
    u.step();
    tx.commit();
  }
  append_metrics(id, samples);
}

std::optional<JobRecord> JobStore::get(const std::string& id) {
  std::lock_guard lock(mu_);
  Stmt s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?").c_str());
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_row(s);
}

std::vector<JobRecord> JobStore::list(const JobFilter& f) {
  std::lock_guard lock(mu_);
  // Without the specs: a listing shows status, and parsing every stored spec made each poll of
  // the jobs page cost 0.5 s and 256 MiB with 60 jobs of 1 MB specs.
  std::string sql = std::string("SELECT ") + kListColumns + " FROM jobs WHERE 1";
  auto in = [&](const char* col, std::size_t n) {
    if (n == 0) return;
    sql += std::string(" AND ") + col + " IN (";
    for (std::size_t i = 0; i < n; ++i) sql += i ? ", ?" : "?";
    sql += ")";
  };
  if (f.sweep) sql += " AND sweep = ?";
  in("status", f.status.size());
  in("process", f.process.size());
  if (f.before_seq > 0) sql += " AND seq < ?";
  if (f.after_seq > 0) sql += " AND seq > ?";
  if (!f.created_min.empty()) sql += " AND created >= ?";
  if (!f.created_max.empty()) sql += " AND created <= ?";
  const char* duration = "(julianday(CASE WHEN finished != '' THEN finished ELSE ? END) - julianday(started)) * 86400.0";
  if (f.min_duration || f.max_duration) sql += " AND started != ''";
  if (f.min_duration) sql += std::string(" AND ") + duration + " >= ?";
  if (f.max_duration) sql += std::string(" AND ") + duration + " <= ?";
  // Newest first; a prev page is the oldest ones after its cursor, turned round below.
  sql += f.after_seq > 0 ? " ORDER BY seq ASC LIMIT ?" : " ORDER BY seq DESC LIMIT ?";
  Stmt s(db_, sql.c_str());
  int k = 1;
  if (f.sweep) s.bind(k++, *f.sweep);
  for (const auto& v : f.status) s.bind(k++, v);
  for (const auto& v : f.process) s.bind(k++, v);
  if (f.before_seq > 0) s.bind(k++, f.before_seq);
  if (f.after_seq > 0) s.bind(k++, f.after_seq);
  if (!f.created_min.empty()) s.bind(k++, f.created_min);
  if (!f.created_max.empty()) s.bind(k++, f.created_max);
  const std::string now = utc_now_rfc3339();
  for (const auto& d : {f.min_duration, f.max_duration}) {
    if (!d) continue;
    s.bind(k++, now);
    s.bind(k++, *d);
  }
  s.bind(k++, static_cast<std::int64_t>(f.limit));
  std::vector<JobRecord> out;
  while (s.step()) out.push_back(read_row(s));
  if (f.after_seq > 0) std::reverse(out.begin(), out.end());
  return out;
}

std::optional<JobRecord> JobStore::claim_next(const std::string& hand_to) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  std::optional<JobRecord> r;
  const std::string now = utc_now_rfc3339();
  {
    // A queued job whose owner asked for it to be dismissed (a DELETE that met it while an
    // executor had it in hand) is dismissed, never run.
    Stmt d(db_, "UPDATE jobs SET status = 'dismissed', message = 'dismissed before it started', finished = ?, updated = ?"
                " WHERE status = 'accepted' AND cancel_requested = 1 AND process != 'sweep' AND executor_ref = ''");
    d.bind(1, now).bind(2, now);
    d.step();
    if (sqlite3_changes(db_) > 0) {
      Stmt q(db_, "SELECT DISTINCT sweep FROM jobs WHERE sweep != '' AND status = 'dismissed' AND finished = ?");
      q.bind(1, now);
      std::vector<std::string> sweeps;
      while (q.step()) sweeps.push_back(q.text(0));
      for (const auto& sw : sweeps) refresh_sweep_locked(sw);
    }
  }
  {
    Stmt s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE status = 'accepted' AND process != 'sweep' AND executor_ref = ''"
                       " ORDER BY seq LIMIT 1").c_str());
    if (!s.step()) {
      tx.commit();
      return std::nullopt;
    }
    r = read_row(s);
  }
  if (!hand_to.empty()) {
    // Handed to another executor: still waiting (accepted), now in its hands.
    Stmt u(db_, "UPDATE jobs SET executor_ref = ?, message = 'being submitted', updated = ?, attempts = attempts + 1 WHERE seq = ?");
    u.bind(1, hand_to).bind(2, now).bind(3, r->seq);
    u.step();
    tx.commit();
    r->executor_ref = hand_to;
    r->message = "being submitted";
    r->updated = now;
    ++r->attempts;
    return r;
  }
  {
    Stmt u(db_, "UPDATE jobs SET status = 'running', message = 'running', started = ?, updated = ?,"
                " attempts = attempts + 1 WHERE seq = ?");
    u.bind(1, now).bind(2, now).bind(3, r->seq);
    u.step();
  }
  if (!r->sweep.empty()) refresh_sweep_locked(r->sweep);
  tx.commit();
  r->status = kRunning;
  r->message = "running";
  r->started = r->updated = now;
  ++r->attempts;
  return r;
}

void JobStore::set_result_file(const std::string& id, const std::string& path) {
  std::lock_guard lock(mu_);
  Stmt s(db_, "UPDATE jobs SET result_file = ? WHERE id = ?");
  s.bind(1, path).bind(2, id);
  s.step();
}

void JobStore::set_progress(const std::string& id, double percent, const json& detail) {
  std::lock_guard lock(mu_);
  Stmt s(db_, "UPDATE jobs SET progress = ?, progress_detail = ?, updated = ? WHERE id = ? AND status = 'running'");
  s.bind(1, percent).bind(2, detail.dump()).bind(3, utc_now_rfc3339()).bind(4, id);
  s.step();
  // A sweep's progress is its runs' mean (a final run counts 100).
  Stmt p(db_, "UPDATE jobs SET progress = (SELECT AVG(CASE WHEN c.status IN ('successful', 'failed', 'dismissed') THEN 100.0"
              " ELSE c.progress END) FROM jobs c WHERE c.sweep = jobs.id) WHERE id = (SELECT sweep FROM jobs WHERE id = ?)");
  p.bind(1, id);
  p.step();
}

void JobStore::append_metrics(const std::string& id, const std::vector<json>& samples) {
  if (samples.empty()) return;
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  std::int64_t seq = 0, n = 0;
  {
    Stmt q(db_, "SELECT seq, (SELECT COALESCE(MAX(n), 0) FROM job_metrics WHERE job_seq = jobs.seq) FROM jobs WHERE id = ?");
    q.bind(1, id);
    if (!q.step()) return;
    seq = q.integer(0);
    n = q.integer(1);
  }
  {
    Stmt ins(db_, "INSERT INTO job_metrics (job_seq, n, body) VALUES (?, ?, ?)");
    for (const auto& m : samples) {
      ins.bind(1, seq).bind(2, ++n).bind(3, m.dump());
      ins.step();
      ins.reset();
    }
  }
  {
    Stmt u(db_, "UPDATE jobs SET metrics = ?, updated = ? WHERE seq = ?");
    u.bind(1, samples.back().dump()).bind(2, utc_now_rfc3339()).bind(3, seq);
    u.step();
  }
  tx.commit();
}

std::vector<std::pair<std::int64_t, json>> JobStore::metrics_since(const std::string& id, std::int64_t after,
                                                                   int limit) {
  std::lock_guard lock(mu_);
  Stmt s(db_, "SELECT n, body FROM (SELECT n, body FROM job_metrics WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)"
              " AND n > ? ORDER BY n DESC LIMIT ?) ORDER BY n");
  s.bind(1, id).bind(2, after).bind(3, static_cast<std::int64_t>(limit));
  std::vector<std::pair<std::int64_t, json>> out;
  while (s.step()) out.emplace_back(s.integer(0), json::parse(s.text(1)));
  return out;
}

void JobStore::finish(const std::string& id, const std::string& status, const std::string& message) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  const std::string now = utc_now_rfc3339();
  // Only a job not yet final: one dismissed meanwhile (a DELETE that met it queued in another
  // executor) stays dismissed.
  Stmt s(db_, "UPDATE jobs SET status = ?, message = ?, finished = ?, updated = ?,"
              " progress = CASE WHEN ? = 'successful' THEN 100 ELSE progress END WHERE id = ?"
              " AND status NOT IN ('successful', 'failed', 'dismissed')");
  s.bind(1, status).bind(2, message).bind(3, now).bind(4, now).bind(5, status).bind(6, id);
  s.step();
  refresh_sweep_of_locked(id);
  tx.commit();
}

void JobStore::requeue(const std::string& id, const std::string& message) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  {
    Stmt d(db_, "DELETE FROM job_metrics WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)");
    d.bind(1, id);
    d.step();
  }
  {
    Stmt s(db_, "UPDATE jobs SET status = 'accepted', message = ?, progress = 0, progress_detail = NULL, executor_ref = '',"
                " metrics = NULL, started = '', updated = ? WHERE id = ? AND status NOT IN ('successful', 'failed', 'dismissed')");
    s.bind(1, message).bind(2, utc_now_rfc3339()).bind(3, id);
    s.step();
  }
  refresh_sweep_of_locked(id);
  tx.commit();
}

std::optional<JobRecord> JobStore::dismiss(const std::string& id, std::string* previous, std::vector<std::string>* running,
                                           std::vector<std::string>* finished) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  std::optional<JobRecord> r;
  {
    Stmt s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?").c_str());
    s.bind(1, id);
    if (!s.step()) return std::nullopt;
    r = read_row(s);
  }
  if (previous) *previous = r->status;
  const std::string now = utc_now_rfc3339();
  if (r->process == kSweepProcess) {
    // Every run at once: queued ones are dismissed, running ones asked to stop; the sweep's
    // status then follows theirs (dismissed once none runs).
    struct Child {
      std::string id, status;
    };
    std::vector<Child> kids;
    {
      Stmt q(db_, "SELECT id, status FROM jobs WHERE sweep = ? ORDER BY sweep_index");
      q.bind(1, id);
      while (q.step()) kids.push_back({q.text(0), q.text(1)});
    }
    const bool was_final = is_final_status(r->status);
    for (const auto& k : kids) {
      if (k.status == kAccepted) {
        Stmt u(db_, "UPDATE jobs SET status = 'dismissed', message = 'dismissed with its sweep before it started', updated = ?,"
                    " finished = ? WHERE id = ?");
        u.bind(1, now).bind(2, now).bind(3, k.id);
        u.step();
        if (finished) finished->push_back(k.id);  // its work folder, if it was interrupted once
      } else if (k.status == kRunning) {
        Stmt u(db_, "UPDATE jobs SET cancel_requested = 1, updated = ? WHERE id = ?");
        u.bind(1, now).bind(2, k.id);
        u.step();
        if (running) running->push_back(k.id);
      } else if (was_final) {
        // A finished sweep dismissed: its runs' results go too.
        if (k.status != kDismissed) {
          Stmt u(db_, "UPDATE jobs SET status = 'dismissed', message = 'dismissed with its sweep; results removed', updated = ?,"
                      " result_file = '' WHERE id = ?");
          u.bind(1, now).bind(2, k.id);
          u.step();
        }
        if (finished) finished->push_back(k.id);
      }
    }
    Stmt u(db_, "UPDATE jobs SET cancel_requested = 1, updated = ? WHERE id = ?");
    u.bind(1, now).bind(2, id);
    u.step();
    refresh_sweep_locked(id);
    Stmt s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?").c_str());
    s.bind(1, id);
    s.step();
    r = read_row(s);
    tx.commit();
    return r;
  }
  if (r->status == kRunning) {
    Stmt u(db_, "UPDATE jobs SET cancel_requested = 1, updated = ? WHERE id = ?");
    u.bind(1, now).bind(2, id);
    u.step();
    r->cancel_requested = true;
  } else if (r->status != kDismissed) {
    const std::string msg = r->status == kAccepted ? "dismissed before it started" : "dismissed; results removed";
    Stmt u(db_, "UPDATE jobs SET status = 'dismissed', message = ?, updated = ?,"
                " finished = CASE WHEN finished = '' THEN ? ELSE finished END WHERE id = ?");
    u.bind(1, msg).bind(2, now).bind(3, now).bind(4, id);
    u.step();
    r->status = kDismissed;
    r->message = msg;
  }
  r->updated = now;
  refresh_sweep_of_locked(id);
  tx.commit();
  return r;
}

std::vector<std::string> JobStore::recover_interrupted(int max_attempts) {
  std::lock_guard lock(mu_);
  Transaction tx(db_);
  std::vector<std::string> ids;
  struct Row {
    std::string id;
    bool cancelled;
    std::int64_t attempts;
  };
  std::vector<Row> rows;
  {
    Stmt s(db_, "SELECT id, cancel_requested, interruptions + 1 FROM jobs WHERE status = 'running' AND process != 'sweep'"
                " AND executor_ref = '' ORDER BY seq");
    while (s.step()) rows.push_back({s.text(0), s.integer(1) != 0, s.integer(2)});
  }
  const std::string now = utc_now_rfc3339();
  for (const auto& [id, cancelled, attempts] : rows) {
    if (!cancelled && attempts >= max_attempts) {
      Stmt u(db_, "UPDATE jobs SET status = 'failed', message = ?, finished = ?, updated = ?, result_file = '',"
                  " interruptions = interruptions + 1 WHERE id = ?");
      u.bind(1, "failed: the daemon stopped while it ran, " + std::to_string(attempts) + " times without a checkpoint in between;"
                    " not re-queued again (its last partial result, if any, is removed)")
          .bind(2, now).bind(3, now).bind(4, id);
      u.step();
      ids.push_back(id);  // its stale files are removed like a re-queued job's
    } else if (cancelled) {
      Stmt u(db_, "UPDATE jobs SET status = 'dismissed', message = 'dismissed (the daemon stopped before the cancel took effect)',"
                  " finished = ?, updated = ? WHERE id = ?");
      u.bind(1, now).bind(2, now).bind(3, id);
      u.step();
    } else {
      Stmt d(db_, "DELETE FROM job_metrics WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)");
      d.bind(1, id);
      d.step();
      Stmt u(db_, "UPDATE jobs SET status = 'accepted', message = 're-queued: the daemon stopped while it ran',"
                  " progress = 0, progress_detail = NULL, metrics = NULL, started = '', updated = ?,"
                  " interruptions = interruptions + 1 WHERE id = ?");
      u.bind(1, now).bind(2, id);
      u.step();
      ids.push_back(id);
    }
    refresh_sweep_of_locked(id);
  }
  tx.commit();
  return ids;
}

std::map<std::string, std::int64_t> JobStore::count_by_status() {
  std::lock_guard lock(mu_);
  std::map<std::string, std::int64_t> m;
  for (const char* s : {kAccepted, kRunning, kSuccessful, kFailed, kDismissed}) m[s] = 0;
  Stmt s(db_, "SELECT status, COUNT(*) FROM jobs GROUP BY status");
  while (s.step()) m[s.text(0)] = s.integer(1);
  return m;
}

}  // namespace colony::server
