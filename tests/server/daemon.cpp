#include "daemon.hpp"

#include <signal.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#ifndef COLONYD_PATH
#error "COLONYD_PATH must name the colonyd binary"
#endif

namespace colony::test {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

Daemon::Daemon(std::vector<std::string> args, std::string data_dir) : args_(std::move(args)), data_dir_(std::move(data_dir)) {
  if (data_dir_.empty()) {
    char tmpl[] = "/tmp/colonyd-test-XXXXXX";
    data_dir_ = mkdtemp(tmpl);
    own_dir_ = true;
  }
  log_path_ = data_dir_ + "/../" + fs::path(data_dir_).filename().string() + ".log";
  port_file_ = data_dir_ + ".port";
  start();
}

Daemon::~Daemon() {
  if (pid_ > 0) terminate(30);
  std::error_code ec;
  if (own_dir_) {
    fs::remove_all(data_dir_, ec);
    fs::remove(log_path_, ec);
  }
  fs::remove(port_file_, ec);
}

void Daemon::start() {
  std::error_code ec;
  fs::remove(port_file_, ec);
  std::vector<std::string> argv = {COLONYD_PATH, "--host", "127.0.0.1", "--port", "0", "--port-file", port_file_,
                                   "--data-dir", data_dir_};
  argv.insert(argv.end(), args_.begin(), args_.end());
  pid_ = fork();
  if (pid_ == 0) {
    const int fd = ::open(log_path_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) { dup2(fd, 2); dup2(fd, 1); }
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  ASSERT_GT(pid_, 0);
  const double until = now_s() + 30;
  while (now_s() < until) {
    std::ifstream f(port_file_);
    if (f >> port_ && port_ > 0) break;
    if (int status = 0; reaped(status)) FAIL() << "colonyd exited at start-up (" << status << "):\n" << log();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_GT(port_, 0) << "colonyd did not write its port:\n" << log();
  httplib::Client c("127.0.0.1", port_);
  c.set_connection_timeout(2);
  while (now_s() < until) {
    if (auto r = c.Get("/health"); r && r->status == 200) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  FAIL() << "colonyd /health never answered:\n" << log();
}

bool Daemon::reaped(int& status) {
  int st = 0;
  if (pid_ <= 0 || waitpid(pid_, &st, WNOHANG) != pid_) return false;
  pid_ = -1;
  status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return true;
}

int Daemon::terminate(double timeout_s) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  // A daemon still draining after a while (a test's job left running): stop its jobs now.
  return wait_exit(timeout_s, 5.0);
}

int Daemon::wait_exit(double timeout_s, double second_signal_after_s) {
  const double start = now_s(), until = start + timeout_s;
  bool second = second_signal_after_s < 0;
  int status = -1;
  while (now_s() < until) {
    if (reaped(status)) return status;
    if (!second && now_s() > start + second_signal_after_s) {
      ::kill(pid_, SIGTERM);
      second = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "colonyd did not exit within " << timeout_s << " s";
  kill9();
  return -1;
}

void Daemon::kill9() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGKILL);
  int st = 0;
  waitpid(pid_, &st, 0);
  pid_ = -1;
}

std::string Daemon::log() const {
  std::ifstream f(log_path_);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::unique_ptr<httplib::Client> Daemon::client(double read_timeout_s) const {
  auto c = std::make_unique<httplib::Client>("127.0.0.1", port_);
  c->set_connection_timeout(5);
  c->set_read_timeout(std::chrono::milliseconds(static_cast<long>(read_timeout_s * 1000)));
  return c;
}

httplib::Result Daemon::get(const std::string& path, const httplib::Headers& h) const { return client()->Get(path, h); }

httplib::Result Daemon::post_json(const std::string& path, const std::string& body, const httplib::Headers& h) const {
  return client()->Post(path, h, body, "application/json");
}

httplib::Result Daemon::del(const std::string& path) const { return client()->Delete(path); }

json Daemon::get_json(const std::string& path) const {
  auto r = get(path);
  if (!r) {
    ADD_FAILURE() << "GET " << path << ": no response";
    return json();
  }
  EXPECT_EQ(r->status, 200) << path << ": " << r->body;
  return json::parse(r->body);
}

std::string Daemon::submit(const std::string& process, const json& spec) const {
  auto r = post_json("/processes/" + process + "/execution", json{{"inputs", spec}}.dump());
  if (!r) {
    ADD_FAILURE() << "submit: no response";
    return "";
  }
  EXPECT_EQ(r->status, 201) << r->body;
  if (r->status != 201) return "";
  return json::parse(r->body).at("jobID").get<std::string>();
}

json Daemon::wait_for(const std::string& id, const std::function<bool(const json&)>& pred, double timeout_s) const {
  const double until = now_s() + timeout_s;
  json s;
  while (now_s() < until) {
    auto r = get("/jobs/" + id);
    if (r && r->status == 200) {
      s = json::parse(r->body);
      if (pred(s)) return s;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  ADD_FAILURE() << "job " << id << " did not reach the wanted state in " << timeout_s << " s; last: " << s.dump();
  return s;
}

json Daemon::wait_final(const std::string& id, double timeout_s) const {
  return wait_for(id, is_final, timeout_s);
}

bool is_final(const json& s) {
  const std::string st = s.value("status", "");
  return st == "successful" || st == "failed" || st == "dismissed";
}

std::vector<SseEvent> read_events(const Daemon& d, const std::string& path, double timeout_s, int* comments,
                                  const std::function<bool(const SseEvent&)>& on_event, const httplib::Headers& headers) {
  std::vector<SseEvent> events;
  std::string buf;
  SseEvent cur;
  bool stop = false;
  auto c = d.client(timeout_s);
  c->Get(path, headers, [&](const char* data, std::size_t n) {
    buf.append(data, n);
    std::size_t pos;
    while ((pos = buf.find('\n')) != std::string::npos) {
      std::string line = buf.substr(0, pos);
      buf.erase(0, pos + 1);
      if (line.empty()) {
        if (!cur.type.empty() || !cur.data.empty()) {
          events.push_back(cur);
          if (on_event && !on_event(cur)) stop = true;
        }
        cur = SseEvent{};
      } else if (line[0] == ':') {
        if (comments) ++*comments;
      } else if (line.rfind("event: ", 0) == 0) cur.type = line.substr(7);
      else if (line.rfind("data: ", 0) == 0) cur.data += line.substr(6);
      else if (line.rfind("id: ", 0) == 0) cur.id = line.substr(4);
    }
    return !stop;
  });
  return events;
}

json short_strip_spec(int seed) {
  return {{"scene", "strip2d"}, {"seed", seed}, {"params", {{"width", 20}}},
          {"stop", {{"time", 0.2}}}, {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.1}}}};
}

json long_strip_spec(double time_h) {
  return {{"scene", "strip2d"}, {"seed", 3}, {"params", {{"width", 60}}},
          {"stop", {{"time", time_h}}}, {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.1}}}};
}

}  // namespace colony::test
