// colonyd: the simulation service. OGC API - Processes over HTTP, a SQLite job store, a worker
// pool, live events. Usage: colonyd --help.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <atomic>
#include <chrono>
#include <memory>
#include <set>
#include <mutex>
#include <string>
#include <thread>

#include <httplib.h>

#include "server/event_hub.hpp"
#include "server/http_api.hpp"
#include "server/http_front.hpp"
#include "server/job_store.hpp"
#include "server/slurm_executor.hpp"
#include "server/worker_pool.hpp"

#ifndef COLONY_WEB_DIR
#define COLONY_WEB_DIR "web"
#endif

namespace fs = std::filesystem;
using namespace colony::server;

namespace {

struct Options {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string data_dir = "data";
  std::string web_dir = COLONY_WEB_DIR;
  std::string port_file;
  int workers = 0;
  int threads_per_job = 0;
  ServiceOptions service;
  double drain_seconds = -1;  // wait for running jobs to finish
  std::string executor = "local";
  SlurmOptions slurm;
};

const char* kUsage =
    "usage: colonyd [options]\n"
    "  --host ADDR             listen address (default 127.0.0.1)\n"
    "  --port N                port, 0 = any free one (default 8080)\n"
    "  --port-file FILE        write the bound port there once listening\n"
    "  --data-dir DIR          job store and results (default ./data)\n"
    "  --workers N             jobs run at once (default: the number of cores)\n"
    "  --threads-per-job N     OpenMP threads of each job (default: cores / workers, at least 1)\n"
    "  --max-queued N          accepted jobs waiting; more answer 429 (default 1000)\n"
    "  --token TOKEN           require 'Authorization: Bearer TOKEN' on every request but /health\n"
    "                          (also read from $COLONYD_TOKEN)\n"
    "  --max-body-bytes N      largest request body (default 1048576)\n"
    "  --max-cells N           per job: a colony stops at N cells (status failed, 'limit reached',\n"
    "                          partial result kept); a spec asking for more answers 400 (default 1e7)\n"
    "  --max-job-seconds S     per job: wall-clock limit, likewise (default 86400)\n"
    "  --max-result-bytes N    per job: result file size limit, likewise (default 17179869184, 16 GiB)\n"
    "  --max-streams N         concurrent event streams (default 64)\n"
    "  --heartbeat-seconds S   event-stream heartbeat (default 5)\n"
    "  --drain-seconds S       on SIGTERM/SIGINT, running jobs get S seconds to finish, then\n"
    "                          are stopped and re-queued (default: as long as they take;\n"
    "                          a second SIGTERM/SIGINT stops and re-queues them at once)\n"
    "  --web-dir DIR           the jobs page (default: the source tree's web/)\n"
    "  --max-sweep-runs N      runs one sweep may make; more answer 400 (default 1000)\n"
    "  --executor local|slurm  where jobs run: this daemon's worker pool (default), or a Slurm\n"
    "                          cluster: each run is an sbatch job running `colony run` on a compute\n"
    "                          node in the data dir, which the nodes must share (docs/CLUSTER.md)\n"
    "  --slurm-partition P     sbatch --partition (default: the cluster's default partition)\n"
    "  --slurm-account A       sbatch --account\n"
    "  --slurm-time T          sbatch --time; a run that reaches it stops with a checkpoint and\n"
    "                          colonyd submits it again (it resumes from there)\n"
    "  --slurm-extra 'ARGS'    more sbatch arguments, split on spaces (e.g. '--qos=low --mem=4G')\n"
    "  --slurm-max-jobs N      Slurm jobs submitted at once (default 1000)\n"
    "  --slurm-poll-seconds S  squeue and the runs' reports, this often (default 2)\n"
    "  --colony PATH           the colony program the compute nodes run (default: the one\n"
    "                          beside this colonyd)\n";

[[noreturn]] void bad(const std::string& msg) {
  std::cerr << "colonyd: " << msg << "\n" << kUsage;
  std::exit(2);
}

long integer_arg(const std::string& name, const char* v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (!*v || *end || x < lo || x > hi)
    bad(name + " must be an integer from " + std::to_string(lo) + " to " + std::to_string(hi) + " (got \"" + v + "\")");
  return x;
}

double number_arg(const std::string& name, const char* v, double lo, double hi) {
  char* end = nullptr;
  const double x = std::strtod(v, &end);
  if (!*v || *end || !(x >= lo && x <= hi))
    bad(name + " must be a number from " + std::to_string(lo) + " to " + std::to_string(hi) + " (got \"" + v + "\")");
  return x;
}

Options parse(int argc, char** argv) {
  Options o;
  if (const char* t = std::getenv("COLONYD_TOKEN")) o.service.token = t;
  o.service.limits.wall_seconds = 86400;
  o.service.limits.result_bytes = std::int64_t{16} << 30;
  o.service.limits.origin = "this server's limits: colonyd --max-cells, --max-job-seconds, --max-result-bytes";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") { std::cout << kUsage; std::exit(0); }
    if (i + 1 >= argc) bad("unknown argument or missing value: " + a);
    const char* v = argv[++i];
    if (a == "--host") o.host = v;
    else if (a == "--port") o.port = static_cast<int>(integer_arg(a, v, 0, 65535));
    else if (a == "--port-file") o.port_file = v;
    else if (a == "--data-dir") o.data_dir = v;
    else if (a == "--web-dir") o.web_dir = v;
    else if (a == "--workers") o.workers = static_cast<int>(integer_arg(a, v, 1, 256));
    else if (a == "--threads-per-job") o.threads_per_job = static_cast<int>(integer_arg(a, v, 1, 256));
    else if (a == "--max-queued") o.service.max_queued = integer_arg(a, v, 0, 1000000);
    else if (a == "--token") o.service.token = v;
    else if (a == "--max-body-bytes") o.service.max_body_bytes = static_cast<std::size_t>(integer_arg(a, v, 1024, 1L << 30));
    else if (a == "--max-cells") o.service.limits.cells = integer_arg(a, v, 1, 1000000000);
    else if (a == "--max-job-seconds") o.service.limits.wall_seconds = number_arg(a, v, 1, 1e8);
    else if (a == "--max-result-bytes") o.service.limits.result_bytes = integer_arg(a, v, 1 << 20, 1L << 50);
    else if (a == "--max-streams") o.service.max_streams = static_cast<int>(integer_arg(a, v, 1, 4096));
    else if (a == "--heartbeat-seconds") o.service.heartbeat_seconds = number_arg(a, v, 0.05, 3600);
    else if (a == "--drain-seconds") o.drain_seconds = number_arg(a, v, 0, 86400);
    else if (a == "--max-sweep-runs") o.service.max_sweep_runs = static_cast<int>(integer_arg(a, v, 1, 100000));
    else if (a == "--executor") {
      o.executor = v;
      if (o.executor != "local" && o.executor != "slurm") bad("--executor must be local or slurm (got \"" + o.executor + "\")");
    } else if (a == "--slurm-partition") o.slurm.partition = v;
    else if (a == "--slurm-account") o.slurm.account = v;
    else if (a == "--slurm-time") o.slurm.time = v;
    else if (a == "--slurm-extra") {
      std::istringstream in(v);
      std::string w;
      while (in >> w) o.slurm.extra.push_back(w);
    } else if (a == "--slurm-max-jobs") o.slurm.max_submitted = static_cast<int>(integer_arg(a, v, 1, 1000000));
    else if (a == "--slurm-poll-seconds") o.slurm.poll_seconds = number_arg(a, v, 0.1, 3600);
    else if (a == "--colony") o.slurm.colony = v;
    else bad("unknown argument " + a);
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (o.workers == 0) o.workers = cores;
  if (o.threads_per_job == 0) o.threads_per_job = std::max(1, cores / o.workers);
  return o;
}

std::mutex log_mu;
void log_line(const std::string& s) {
  const std::string line = utc_now_rfc3339() + " " + s + "\n";
  std::lock_guard lock(log_mu);
  std::fwrite(line.data(), 1, line.size(), stderr);
  std::fflush(stderr);
}

// Temporary files of interrupted writes never become results: remove them at start-up. A
// re-queued job keeps its work folder (result.h5.partial: checkpoint and journal) to resume
// from; one that was given up on (failed) loses it.
void remove_stale_files(JobStore& store, const std::string& data_dir, const std::vector<std::string>& requeued) {
  std::error_code ec;
  // The folders of runs going on in Slurm are theirs: their temporary files are live.
  std::set<std::string> live;
  for (const auto& r : store.handed_on("")) live.insert(r.id);
  for (const auto& dir : fs::directory_iterator(fs::path(data_dir) / "jobs", ec)) {
    if (!dir.is_directory() || live.count(dir.path().filename().string())) continue;
    for (const auto& f : fs::directory_iterator(dir.path(), ec))
      if (f.path().filename().string().find(".tmp.") != std::string::npos) fs::remove(f.path(), ec);
  }
  for (const auto& id : requeued) {
    const fs::path dir = WorkerPool::job_dir(data_dir, id);
    fs::remove(dir / "result.h5", ec);
    const auto r = store.get(id);
    if (!r || is_final_status(r->status)) fs::remove_all(dir / "result.h5.partial", ec);
  }
}

// cpp-httplib 0.11 (the Debian build) listens with a backlog of 5, compiled into the shared
// library: a burst of 50 connections overflowed it and some clients never got an answer.
// Linux lets listen() be called again on a listening socket to change its backlog.
void raise_listen_backlog(int port) {
  for (int fd = 0; fd < 1024; ++fd) {
    int accepting = 0;
    socklen_t len = sizeof accepting;
    if (getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &accepting, &len) != 0 || !accepting) continue;
    sockaddr_storage addr{};
    socklen_t alen = sizeof addr;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &alen) != 0) continue;
    int p = -1;
    if (addr.ss_family == AF_INET) p = ntohs(reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
    else if (addr.ss_family == AF_INET6) p = ntohs(reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port);
    if (p == port) ::listen(fd, SOMAXCONN);
  }
}

void write_port_file(const std::string& path, int port) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    f << port << "\n";
  }
  fs::rename(tmp, path);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt = parse(argc, argv);
  // Room for every connection the front lets wait, plus the store's, the results' and the
  // streams': the soft descriptor limit up to the hard one.
  if (rlimit rl{}; getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur < rl.rlim_max) {
    rl.rlim_cur = rl.rlim_max;
    setrlimit(RLIMIT_NOFILE, &rl);
  }
  opt.service.data_dir = opt.data_dir;
  opt.service.web_dir = opt.web_dir;

  // Signals are taken by one thread with sigwait; every other thread has them blocked.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);

  try {
    fs::create_directories(fs::path(opt.data_dir) / "jobs");
    JobStore store((fs::path(opt.data_dir) / "jobs.sqlite").string());
    if (const auto in_slurm = store.handed_on("slurm:"); !in_slurm.empty() && opt.executor != "slurm") {
      // They run (or wait) in Slurm: only a daemon with --executor slurm follows them.
      log_line("colonyd: " + std::to_string(in_slurm.size()) + " jobs of this data dir are in Slurm (e.g. " + in_slurm[0].id +
               ", " + in_slurm[0].executor_ref + "): start with --executor slurm to follow them");
      return 2;
    }
    const auto requeued = store.recover_interrupted();
    for (const auto& id : requeued)
      if (const auto r = store.get(id)) log_line("job " + id + ": running -> " + r->status + " (" + r->message + ")");
    remove_stale_files(store, opt.data_dir, requeued);

    EventHub hub;
    Service* service_ptr = nullptr;
    WorkerOptions wo;
    wo.workers = opt.workers;
    wo.threads_per_job = opt.threads_per_job;
    wo.data_dir = opt.data_dir;
    wo.limits = opt.service.limits;
    const StatusJson status_json = [&](const JobRecord& r) { return service_ptr->status_info(r); };
    std::unique_ptr<Executor> executor;
    std::string executor_note;
    if (opt.executor == "slurm") {
      SlurmOptions so = opt.slurm;
      so.data_dir = fs::absolute(opt.data_dir).lexically_normal().string();
      if (so.colony.empty()) so.colony = (fs::read_symlink("/proc/self/exe").parent_path() / "colony").string();
      so.colony = fs::absolute(so.colony).string();
      if (!fs::exists(so.colony)) {
        log_line("colonyd: --colony " + so.colony + " does not exist (the program the compute nodes run)");
        return 2;
      }
      so.threads_per_job = opt.threads_per_job;
      so.limits = opt.service.limits;
      executor_note = "Slurm (partition " + (so.partition.empty() ? std::string("default") : so.partition) + ", " +
                      std::to_string(so.threads_per_job) + " threads per run, " + so.colony + ")";
      executor = std::make_unique<SlurmExecutor>(store, hub, so, status_json, log_line);
    } else {
      executor_note = std::to_string(opt.workers) + " workers x " + std::to_string(opt.threads_per_job) + " threads";
      executor = std::make_unique<WorkerPool>(store, hub, wo, status_json, log_line);
    }
    Executor& pool = *executor;
    Service service(store, hub, pool, opt.service, log_line);
    service_ptr = &service;

    // Requests are read whole by the front's event loop; a worker thread is taken only by a whole
    // request. Room for every allowed event stream plus the ordinary requests, so that streams
    // can never starve /health.
    FrontOptions front;
    front.workers = opt.service.max_streams + 32;
    front.max_body_bytes = opt.service.max_body_bytes;
    front.log = log_line;
    if (rlimit rl{}; getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY)
      front.max_waiting = static_cast<int>(std::clamp<rlim_t>(rl.rlim_cur / 2, 64, 1024));
    GuardedServer svr(front);
    svr.set_tcp_nodelay(true);  // headers and body go in two writes: without it, Nagle + delayed ACK add 40 ms
    service.install(svr);

    int port = opt.port;
    if (port == 0) port = svr.bind_to_any_port(opt.host);
    else if (!svr.bind_to_port(opt.host, port)) port = -1;
    if (port <= 0) {
      log_line("cannot listen on " + opt.host + ":" + std::to_string(opt.port));
      return 1;
    }
    raise_listen_backlog(port);
    pool.start();
    log_line("colonyd listening on http://" + opt.host + ":" + std::to_string(port) + " (data " + opt.data_dir +
             ", " + executor_note + ", token " + (opt.service.token.empty() ? "off" : "on") + ")");
    if (!opt.port_file.empty()) write_port_file(opt.port_file, port);

    // First SIGTERM/SIGINT: drain. A second one while draining: stop the running jobs now
    // (they are re-queued). The drain's end wakes this thread with a signal of its own.
    std::atomic<bool> drained{false}, listen_returned{false};
    std::mutex drainer_mu;  // the drainer may finish before its std::thread object is assigned
    std::thread drainer;
    std::thread signals([&] {
      int received = 0;
      while (!drained) {
        int sig = 0;
        sigwait(&sigs, &sig);
        if (drained) break;
        if (++received == 1) {
          log_line(std::string("received ") + (sig == SIGTERM ? "SIGTERM" : "SIGINT") +
                   ": draining (new jobs answer 503; running jobs " +
                   (opt.drain_seconds < 0 ? std::string("finish; signal again to stop them now")
                                          : "get " + std::to_string(opt.drain_seconds) + " s") + ")");
          service.set_draining(true);
          std::lock_guard lock(drainer_mu);
          drainer = std::thread([&] {
            pool.drain(opt.drain_seconds);
            hub.shutdown();
            // stop() does nothing until listen_after_bind has started: a signal right after
            // start-up must still end the server.
            while (!listen_returned) {
              svr.stop();
              std::this_thread::sleep_for(std::chrono::milliseconds(20));
            }
          });
        } else {
          log_line("second signal: stopping running jobs now (they are re-queued)");
          pool.stop_now();
        }
      }
    });
    const bool ok = svr.listen_after_bind();
    listen_returned = true;
    if (!ok && !hub.shutting_down()) {
      log_line("the HTTP server stopped unexpectedly: draining");
      pthread_kill(signals.native_handle(), SIGTERM);
    }
    // Wait for the drain, then release the signal thread.
    while (!hub.shutting_down()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    {
      std::lock_guard lock(drainer_mu);
      if (drainer.joinable()) drainer.join();
    }
    drained = true;
    pthread_kill(signals.native_handle(), SIGTERM);
    signals.join();
    svr.shutdown_front();
    log_line("colonyd stopped");
    return 0;
  } catch (const std::exception& e) {
    log_line(std::string("colonyd: fatal: ") + e.what());
    return 1;
  }
}
