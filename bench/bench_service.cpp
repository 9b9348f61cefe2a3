// bench_service: what the service costs. Side by side in one run:
//  1. overhead on a simulation: the same spec through `colony run` and through colonyd
//     (--workers 1 --threads-per-job T, submit -> final status seen over SSE), alternated;
//  2. requests per second and latency of GET /jobs/{id} and GET /health while jobs run.
// The numbers in docs/BENCHMARKS.md come from this program.
//
//   bench_service [--colony PATH] [--colonyd PATH] [--repeats 3] [--time 0.8] [--threads 1]
//                 [--clients 4] [--seconds 5]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Daemon {
  pid_t pid = -1;
  int port = 0;
  std::string dir;
  Daemon(const std::string& bin, const std::vector<std::string>& extra) {
    char t[] = "/tmp/colony-bench-XXXXXX";
    dir = mkdtemp(t);
    const std::string port_file = dir + "/port";
    pid = fork();
    if (pid == 0) {
      std::vector<std::string> a = {bin, "--port", "0", "--port-file", port_file, "--data-dir", dir + "/data"};
      a.insert(a.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& s : a) argv.push_back(s.data());
      argv.push_back(nullptr);
      std::freopen("/dev/null", "w", stderr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    for (int k = 0; k < 3000 && port == 0; ++k) {
      std::ifstream f(port_file);
      f >> port;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  ~Daemon() {
    kill(pid, SIGTERM);
    waitpid(pid, nullptr, 0);
    fs::remove_all(dir);
  }
};

std::string submit(httplib::Client& c, const json& spec) {
  auto r = c.Post("/processes/" + spec["scene"].get<std::string>() + "/execution", spec.dump(), "application/json");
  if (!r || r->status != 201) {
    std::fprintf(stderr, "submit failed: %s\n", r ? r->body.c_str() : "no response");
    std::exit(1);
  }
  return json::parse(r->body)["jobID"];
}

// Blocks on the job's event stream until it ends (the final status).
void wait_stream(int port, const std::string& id) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(3600);
  c.Get("/jobs/" + id + "/events", [](const char*, std::size_t) { return true; });
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string colony = "build/bin/colony", colonyd = "build/bin/colonyd";
  int repeats = 3, threads = 1, clients = 4;
  double time_h = 0.8, seconds = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--colony") colony = v;
    else if (a == "--colonyd") colonyd = v;
    else if (a == "--repeats") repeats = std::stoi(v);
    else if (a == "--time") time_h = std::stod(v);
    else if (a == "--threads") threads = std::stoi(v);
    else if (a == "--clients") clients = std::stoi(v);
    else if (a == "--seconds") seconds = std::stod(v);
    else { std::fprintf(stderr, "unknown argument %s\n", a.c_str()); return 2; }
  }
  const json spec = {{"scene", "strip2d"}, {"seed", 3}, {"params", {{"width", 60}}}, {"stop", {{"time", time_h}}},
                     {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.1}}}};

  // 1. Overhead on one simulation.
  std::printf("== overhead: strip2d W=60 to t=%.2f h, %d thread(s), %d alternating repeats\n", time_h, threads, repeats);
  std::vector<double> cli, svc;
  {
    Daemon d(colonyd, {"--workers", "1", "--threads-per-job", std::to_string(threads)});
    httplib::Client c("127.0.0.1", d.port);
    const std::string spec_path = d.dir + "/spec.json";
    std::ofstream(spec_path) << spec.dump();
    for (int k = 0; k < repeats; ++k) {
      double t = now_s();
      const std::string cmd = colony + " run " + spec_path + " -o " + d.dir + "/cli.h5 --quiet --threads " +
                              std::to_string(threads) + " 2>/dev/null";
      if (std::system(cmd.c_str()) != 0) { std::fprintf(stderr, "colony run failed\n"); return 1; }
      cli.push_back(now_s() - t);
      t = now_s();
      const std::string id = submit(c, spec);
      wait_stream(d.port, id);
      svc.push_back(now_s() - t);
      std::printf("  repeat %d: colony run %.3f s, colonyd %.3f s (ratio %.4f)\n", k + 1, cli.back(), svc.back(),
                  svc.back() / cli.back());
    }
  }
  std::printf("  median: colony run %.3f s, colonyd %.3f s, overhead %+.2f%%\n", median(cli), median(svc),
              100 * (median(svc) / median(cli) - 1));

  // 2. Request rates with two jobs running.
  std::printf("== requests: %d client threads, %.0f s per endpoint, 2 jobs running (2 workers x 1 thread)\n", clients, seconds);
  {
    Daemon d(colonyd, {"--workers", "2", "--threads-per-job", "1"});
    httplib::Client c("127.0.0.1", d.port);
    json longer = spec;
    longer["stop"]["time"] = 5.0;
    const std::string a = submit(c, longer), b = submit(c, longer);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    for (const std::string& path : std::vector<std::string>{"/jobs/" + a, "/health"}) {
      std::atomic<long> ok{0}, failed{0};
      std::vector<std::vector<double>> lat(clients);
      std::vector<std::thread> ts;
      const double until = now_s() + seconds;
      for (int k = 0; k < clients; ++k)
        ts.emplace_back([&, k] {
          httplib::Client cc("127.0.0.1", d.port);
          cc.set_keep_alive(true);
          cc.set_tcp_nodelay(true);
          while (now_s() < until) {
            const double t = now_s();
            auto r = cc.Get(path);
            if (r && r->status == 200) { ++ok; lat[k].push_back(now_s() - t); } else ++failed;
          }
        });
      for (auto& t : ts) t.join();
      std::vector<double> all;
      for (auto& l : lat) all.insert(all.end(), l.begin(), l.end());
      std::sort(all.begin(), all.end());
      const double p50 = all.empty() ? 0 : all[all.size() / 2], p99 = all.empty() ? 0 : all[all.size() * 99 / 100];
      std::printf("  GET %-40s %8.0f req/s  p50 %.2f ms  p99 %.2f ms  failed %ld\n",
                  (path.size() > 12 ? "/jobs/{id}" : path).c_str(), ok / seconds, 1e3 * p50, 1e3 * p99, failed.load());
    }
    c.Delete("/jobs/" + a);
    c.Delete("/jobs/" + b);
  }
  return 0;
}
