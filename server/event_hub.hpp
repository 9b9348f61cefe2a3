// Live job events for subscribers (the SSE streams): per job a channel with a short buffer of
// recent events, each numbered. A subscriber keeps a cursor and waits for events after it.
// The complete metrics history lives in the job store; this is only the live tail.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace colony::server {

struct Event {
  std::uint64_t seq = 0;     // channel order
  std::string type;          // "status", "progress" or "metrics"
  nlohmann::json data;
  std::int64_t metrics_n = 0;  // for metrics: the sample number in the job store
};

class EventHub {
 public:
  struct Channel {
    std::deque<Event> events;  // the newest kBuffer
    std::uint64_t next_seq = 1;
    bool closed = false;       // the job reached a final status
    int subscribers = 0;
  };
  // Larger than what a job publishes between two store flushes (<= 256 metrics, 0.5 s), so a
  // new subscriber finds every sample either in the store or here.
  static constexpr std::size_t kBuffer = 4096;

  void publish(const std::string& job, const std::string& type, const nlohmann::json& data,
               std::int64_t metrics_n = 0);
  // Publishes the final status and closes the channel; later subscribers read the store.
  void close(const std::string& job, const nlohmann::json& final_status);

  class Subscription {
   public:
    Subscription(EventHub& hub, std::string job);
    ~Subscription();
    Subscription(const Subscription&) = delete;
    Subscription& operator=(const Subscription&) = delete;
    // Events after the cursor, waiting up to `timeout` for one. `ended`: the channel is closed
    // and everything in it was read, or the hub is shutting down.
    std::vector<Event> wait(std::chrono::milliseconds timeout, bool& ended);
    // Events up to this seq were in the buffer when the subscription began: wait() returns them
    // too (so that metrics not yet flushed to the store are not missed); the reader skips what
    // it already has.
    std::uint64_t start_seq() const { return start_seq_; }

   private:
    EventHub& hub_;
    std::string job_;
    std::shared_ptr<Channel> ch_;
    std::uint64_t cursor_ = 0;  // last seq read
    std::uint64_t start_seq_ = 0;
  };

  // Wakes every subscriber and makes them end (daemon shutdown).
  void shutdown();
  bool shutting_down() const;

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Channel>> channels_;
  bool shutdown_ = false;
};

}  // namespace colony::server
