// The daemon's front door: an httplib::Server whose connections are read by one event loop
// (epoll) until a whole request, head and body, has arrived, and only then handed to a worker
// thread that runs httplib's routing on it. A slow or stalled client therefore holds a file
// descriptor and a buffer, never a thread: 100 connections sending a header line every 3 s
// (which froze every endpoint when each connection held a pool thread and each byte reset the
// read timeout) leave /health answering at once.
//
// Each request is bounded by total time (head, then body), by size, and by connections per client
// and in all (the oldest waiting connection is dropped when a cap is reached, so a flood cannot
// shut out a new, quick request). The head is checked before httplib sees it: a duplicate or
// malformed Content-Length (request smuggling behind a proxy) answers 400, a chunked body (which
// bypassed the body size limit in httplib 0.11) 411, a body over the limit 413 before it is read,
// and a Range header that is not a valid bytes range set is dropped (RFC 9110: ignored, 200).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <httplib.h>

namespace colony::server {

struct FrontOptions {
  double header_seconds = 10;      // from a request's first byte to the end of its head
  double body_seconds = 30;        // from the end of the head to the end of the body
  double keep_alive_seconds = 2;   // an idle connection waits this long for its next request
  std::size_t max_head_bytes = 16 * 1024;
  std::size_t max_body_bytes = 1 << 20;
  int max_waiting = 1024;          // connections waiting for a whole request, all clients
  int max_waiting_per_client = 128;
  int keep_alive_max_count = 100;  // requests per connection
  int workers = 96;                // threads that handle whole requests (event streams hold one each)
  int write_timeout_seconds = 30;  // a response write that cannot proceed this long ends the connection
  std::function<void(const std::string&)> log;
};

class GuardedServer : public httplib::Server {
 public:
  explicit GuardedServer(FrontOptions opt);
  ~GuardedServer() override;
  GuardedServer(const GuardedServer&) = delete;
  GuardedServer& operator=(const GuardedServer&) = delete;

  // Closes every connection and joins the event loop and the workers. Call after
  // listen_after_bind has returned (and after long-running handlers were told to end).
  void shutdown_front();
  int waiting_connections() const { return waiting_.load(); }

  struct Connection;  // one client connection (defined in http_front.cpp)

 private:
  // httplib calls this on its own pool for every accepted socket: hand it to the event loop.
  bool process_and_close_socket(socket_t sock) override;

  void loop();
  void adopt(std::unique_ptr<Connection> c);  // from any thread: to the event loop
  void serve(std::unique_ptr<Connection> c);  // on a worker: one whole request

  FrontOptions opt_;
  int epoll_ = -1, wake_ = -1;
  std::mutex mu_;
  std::deque<std::unique_ptr<Connection>> incoming_;
  std::atomic<bool> stopping_{false};
  std::atomic<int> waiting_{0};
  std::unique_ptr<httplib::ThreadPool> workers_;
  std::thread loop_thread_;
};

// For tests: is `value` a Range header this server honours (a valid bytes range set)?
bool valid_range_header(const std::string& value);

}  // namespace colony::server
