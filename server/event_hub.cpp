#include "server/event_hub.hpp"

namespace colony::server {

void EventHub::publish(const std::string& job, const std::string& type, const nlohmann::json& data,
                       std::int64_t metrics_n) {
  {
    std::lock_guard lock(mu_);
    auto it = channels_.find(job);
    if (it == channels_.end()) {
      // Nobody listens yet: keep the channel anyway so that a subscriber arriving later in the
      // run sees the live tail (the history is in the store).
      it = channels_.emplace(job, std::make_shared<Channel>()).first;
    }
    Channel& c = *it->second;
    c.events.push_back({c.next_seq++, type, data, metrics_n});
    if (c.events.size() > kBuffer) c.events.pop_front();
  }
  cv_.notify_all();
}

void EventHub::close(const std::string& job, const nlohmann::json& final_status) {
  {
    std::lock_guard lock(mu_);
    auto it = channels_.find(job);
    if (it != channels_.end()) {
      Channel& c = *it->second;
      c.events.push_back({c.next_seq++, "status", final_status, 0});
      if (c.events.size() > kBuffer) c.events.pop_front();
      c.closed = true;
      channels_.erase(it);  // subscribers keep their shared_ptr until they have read it all
    }
  }
  cv_.notify_all();
}

EventHub::Subscription::Subscription(EventHub& hub, std::string job) : hub_(hub), job_(std::move(job)) {
  std::lock_guard lock(hub_.mu_);
  auto it = hub_.channels_.find(job_);
  if (it == hub_.channels_.end()) it = hub_.channels_.emplace(job_, std::make_shared<Channel>()).first;
  ch_ = it->second;
  ++ch_->subscribers;
  start_seq_ = ch_->next_seq - 1;
}

EventHub::Subscription::~Subscription() {
  std::lock_guard lock(hub_.mu_);
  --ch_->subscribers;
  // A channel that no job publishes to (the job was already final) goes with its last reader.
  auto it = hub_.channels_.find(job_);
  if (it != hub_.channels_.end() && it->second == ch_ && ch_->subscribers == 0 && ch_->events.empty())
    hub_.channels_.erase(it);
}

std::vector<Event> EventHub::Subscription::wait(std::chrono::milliseconds timeout, bool& ended) {
  std::unique_lock lock(hub_.mu_);
  auto ready = [&] {
    return hub_.shutdown_ || ch_->closed || (!ch_->events.empty() && ch_->events.back().seq > cursor_);
  };
  hub_.cv_.wait_for(lock, timeout, ready);
  std::vector<Event> out;
  for (const Event& e : ch_->events)
    if (e.seq > cursor_) out.push_back(e);
  if (!out.empty()) cursor_ = out.back().seq;
  ended = hub_.shutdown_ || ch_->closed;
  return out;
}

void EventHub::shutdown() {
  {
    std::lock_guard lock(mu_);
    shutdown_ = true;
  }
  cv_.notify_all();
}

bool EventHub::shutting_down() const {
  std::lock_guard lock(mu_);
  return shutdown_;
}

}  // namespace colony::server
