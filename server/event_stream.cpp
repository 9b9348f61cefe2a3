// GET /jobs/{jobID}/events: Server-Sent Events. A subscriber gets the job's current state
// first (its stored metrics history, its last progress and status), then the live tail from
// the event hub, a heartbeat comment every --heartbeat-seconds, and the end of the stream after
// the final status (or at shutdown). Metrics carry their sample number as the event id, so
// duplicates between the stored history and the live tail are dropped and Last-Event-ID
// resumes after a sample.
#include <chrono>

#include "server/http_api.hpp"

namespace colony::server {

using nlohmann::json;
using httplib::Request;
using httplib::Response;

namespace {

std::string sse_event(const std::string& type, const json& data, std::int64_t id = 0) {
  std::string s = "event: " + type + "\n";
  if (id > 0) s += "id: " + std::to_string(id) + "\n";
  json d = data;
  absolute_links(d);  // on the request's own thread: its base URL
  s += "data: " + d.dump() + "\n\n";
  return s;
}

}  // namespace

void Service::events(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  if (streams_.fetch_add(1) >= opt_.max_streams) {
    --streams_;
    res.set_header("Retry-After", "5");
    write_problem(res, 503, "urn:colony:problem:too-many-streams", "Service Unavailable",
                  "already " + std::to_string(opt_.max_streams) + " event streams open (--max-streams)");
    return;
  }
  std::int64_t after = 0;
  if (req.has_header("Last-Event-ID")) after = std::atoll(req.get_header_value("Last-Event-ID").c_str());
  struct State {
    std::unique_ptr<EventHub::Subscription> sub;
    bool first = true;
    std::int64_t replayed = 0;  // metrics numbers already sent
    std::chrono::steady_clock::time_point last_beat = std::chrono::steady_clock::now();
  };
  auto st = std::make_shared<State>();
  // Subscribe before reading the store: an event after the read is then in the channel.
  st->sub = std::make_unique<EventHub::Subscription>(hub_, r->id);
  st->replayed = after;
  const std::string id = r->id;
  const auto heartbeat = std::chrono::milliseconds(static_cast<long>(1000 * opt_.heartbeat_seconds));
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider(
      "text/event-stream",
      [this, st, id, heartbeat](std::size_t, httplib::DataSink& sink) {
       try {
        if (st->first) {
          st->first = false;
          auto now = store_.get(id);
          if (!now) { sink.done(); return true; }
          // The current state first: a finished job's stream is its history, then its final status.
          const bool final = is_final_status(now->status);
          std::string out = "retry: 3000\n\n";
          if (!final) out += sse_event("status", status_info(*now));
          for (const auto& [n, m] : store_.metrics_since(id, st->replayed, opt_.metrics_replay)) {
            out += sse_event("metrics", m, n);
            st->replayed = n;
          }
          if (!now->progress_detail.is_null()) out += sse_event("progress", now->progress_detail);
          if (final) out += sse_event("status", status_info(*now));
          if (!sink.write(out.data(), out.size())) return false;
          if (final) sink.done();
          return true;
        }
        bool ended = false;
        const auto evs = st->sub->wait(heartbeat, ended);
        std::string out;
        for (const Event& e : evs) {
          if (e.type == "metrics") {
            if (e.metrics_n <= st->replayed) continue;  // already sent from the store
            st->replayed = e.metrics_n;
          } else if (e.seq <= st->sub->start_seq()) {
            continue;  // a status or progress older than the state sent first
          }
          out += sse_event(e.type, e.data, e.type == "metrics" ? e.metrics_n : 0);
        }
        // A heartbeat every heartbeat_seconds, busy or idle: proxies and clients can rely on it.
        const auto now = std::chrono::steady_clock::now();
        if (!ended && now - st->last_beat >= heartbeat) {
          out += ": heartbeat\n\n";
          st->last_beat = now;
        }
        if (!out.empty() && !sink.write(out.data(), out.size())) return false;
        if (ended) sink.done();
        return true;
       } catch (const std::exception& e) {
        // Outside httplib's handler try: an exception here would end the process.
        log_(std::string("event stream of job ") + id + ": " + e.what());
        return false;
       }
      },
      [this, st](bool) {
        st->sub.reset();
        --streams_;
      });
}

}  // namespace colony::server
