// Test helper: starts build/bin/colonyd on a free 127.0.0.1 port with its own data dir, and
// talks to it over real HTTP.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

namespace colony::test {

class Daemon {
 public:
  // `data_dir` "" = a fresh temporary one (removed at destruction). Extra arguments after.
  explicit Daemon(std::vector<std::string> args = {}, std::string data_dir = "");
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  void start();                  // waits until /health answers
  int terminate(double timeout_s = 60);  // SIGTERM, waits; returns the exit status
  void kill9();                  // SIGKILL, waits
  // Waits for it to exit (sending one more SIGTERM after `second_signal_after_s`, if >= 0);
  // its exit status.
  int wait_exit(double timeout_s, double second_signal_after_s = -1);
  pid_t pid() const { return pid_; }
  bool running() const { return pid_ > 0; }
  int port() const { return port_; }
  const std::string& data_dir() const { return data_dir_; }
  std::string log() const;       // everything it wrote to stderr
  std::unique_ptr<httplib::Client> client(double read_timeout_s = 30) const;

  // Convenience calls (a fresh connection each).
  httplib::Result get(const std::string& path, const httplib::Headers& h = {}) const;
  httplib::Result post_json(const std::string& path, const std::string& body, const httplib::Headers& h = {}) const;
  httplib::Result del(const std::string& path) const;
  nlohmann::json get_json(const std::string& path) const;  // asserts 200
  // Submits and returns the job id (asserts 201).
  std::string submit(const std::string& process, const nlohmann::json& spec) const;
  // Polls GET /jobs/{id} until `pred(statusInfo)`; returns the last statusInfo.
  nlohmann::json wait_for(const std::string& id, const std::function<bool(const nlohmann::json&)>& pred,
                          double timeout_s = 120) const;
  nlohmann::json wait_final(const std::string& id, double timeout_s = 120) const;

 private:
  bool reaped(int& status);  // it has exited (status set)
  std::vector<std::string> args_;
  std::string data_dir_, log_path_, port_file_;
  bool own_dir_ = false;
  pid_t pid_ = -1;
  int port_ = 0;
};

// One Server-Sent Event as a client sees it.
struct SseEvent {
  std::string type, id, data;
};
// Reads /jobs/{id}/events until the server ends the stream (or the timeout); `on_event` may
// return false to stop early. Returns the events in order; `comments` counts heartbeats.
std::vector<SseEvent> read_events(const Daemon& d, const std::string& path, double timeout_s,
                                  int* comments = nullptr,
                                  const std::function<bool(const SseEvent&)>& on_event = nullptr,
                                  const httplib::Headers& headers = {});

bool is_final(const nlohmann::json& status_info);
nlohmann::json short_strip_spec(int seed = 1);  // ~0.1-0.3 s
nlohmann::json long_strip_spec(double time_h);   // strip2d W = 60 up to time_h (0.6 h ~ 3 s)

}  // namespace colony::test
