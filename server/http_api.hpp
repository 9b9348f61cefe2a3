// The HTTP face of the daemon: OGC API - Processes 1.0 (Core, JSON, Job list, Dismiss) plus
// event streams, health and Prometheus metrics. Every route is one entry of a table that also
// produces the OpenAPI document (/api), so the document cannot list a route that does not
// exist or miss one that does. Knows nothing of physics: api/ parses and checks run specs.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/event_hub.hpp"
#include "server/executor.hpp"
#include "server/job_store.hpp"
#include "server/worker_pool.hpp"

namespace colony::server {

struct ServiceOptions {
  std::string data_dir;
  std::string web_dir;             // the jobs page (index.html, app.js, style.css)
  std::string token;               // "" = no authentication
  std::int64_t max_queued = 1000;  // accepted jobs waiting; more answer 429
  std::size_t max_body_bytes = 1 << 20;
  int max_streams = 64;            // concurrent event streams; more answer 503
  double heartbeat_seconds = 5;    // SSE comment when nothing else was sent
  int metrics_replay = 5000;       // newest samples a late SSE subscriber is sent first
  int max_renders = 2;             // pictures drawn at once; more answer 503 (each takes a core)
  colony::RunLimits limits;        // per job; a spec exceeding one it fixes in advance answers 400
  int max_sweep_runs = 1000;       // runs one sweep may make; more answer 400
};

// The URL this server is reached at by the request's client, for absolute links: scheme, host
// and path prefix, from a reverse proxy's Forwarded / X-Forwarded-Proto, -Host, -Prefix headers
// when it sets them, else from Host (else the local address). No trailing slash.
std::string request_base_url(const httplib::Request& req);
// Prefixes every "href" that is an absolute path ("/jobs/..") with the base URL of the request
// this thread is answering (links in JSON answers are absolute: OWSLib needs them so).
void absolute_links(nlohmann::json& j);

// The {name} segments of an OpenAPI path, in order.
std::vector<std::string> path_parameters(const std::string& path);

struct Route {
  std::string method;  // GET, POST, DELETE
  std::string path;    // OpenAPI form, e.g. /jobs/{jobId}
  std::string operation_id, summary;
  std::vector<int> responses;  // the status codes it can answer with
  httplib::Server::Handler handler;
};

class Service {
 public:
  Service(JobStore& store, EventHub& hub, Executor& pool, ServiceOptions opt, Logger log);
  // Registers every route, the error, exception and auth handlers, the request logger.
  void install(httplib::Server& svr);
  // Draining: new submissions answer 503, /ready answers 503.
  void set_draining(bool d) { draining_ = d; }
  const std::vector<Route>& routes() const { return routes_; }
  nlohmann::json openapi() const;
  // statusInfo of OGC API - Processes, with our progress_detail and metrics.
  nlohmann::json status_info(const JobRecord& r) const;

 private:
  void build_routes();
  void landing(const httplib::Request&, httplib::Response&);
  void conformance(const httplib::Request&, httplib::Response&);
  void api_doc(const httplib::Request&, httplib::Response&);
  void processes(const httplib::Request&, httplib::Response&);
  void process(const httplib::Request&, httplib::Response&);
  void execute(const httplib::Request&, httplib::Response&);
  void execute_sweep(const httplib::Request&, httplib::Response&);
  void jobs(const httplib::Request&, httplib::Response&);
  void job(const httplib::Request&, httplib::Response&);
  void dismiss(const httplib::Request&, httplib::Response&);
  void continuation(const httplib::Request&, httplib::Response&);
  void results(const httplib::Request&, httplib::Response&);
  void sweep_result(const JobRecord& sweep, const std::string& name, httplib::Response&);
  void result_file(const httplib::Request&, httplib::Response&);
  void events(const httplib::Request&, httplib::Response&);
  void frames(const httplib::Request&, httplib::Response&);
  void frame(const httplib::Request&, httplib::Response&);
  void observables(const httplib::Request&, httplib::Response&);
  // The file to read a job's snapshots from: its result, or while it runs the file being
  // written ("" if neither exists yet; a 404 is then written).
  // frames: how many of its snapshots may be read (-1: all; a running job's newest may be
  // half-written).
  std::string snapshot_file(const JobRecord& r, httplib::Response& res, int& frames);
  void health(const httplib::Request&, httplib::Response&);
  void ready(const httplib::Request&, httplib::Response&);
  void prometheus(const httplib::Request&, httplib::Response&);
  void web_asset(const httplib::Request&, httplib::Response&);
  // The job named by the path, or a 404 already written.
  std::optional<JobRecord> find_job(const httplib::Request&, httplib::Response&);
  void count_request(int status);

  JobStore& store_;
  EventHub& hub_;
  Executor& pool_;
  ServiceOptions opt_;
  Logger log_;
  std::vector<Route> routes_;
  std::atomic<bool> draining_{false};
  std::atomic<int> streams_{0};
  std::atomic<int> renders_{0};  // pictures being drawn now (bounded: max_renders)
  std::mutex counts_mu_;
  std::map<int, std::int64_t> requests_by_code_;
  double started_ = 0;
};

// RFC 7807 problem details (the OGC exception schema: type, title, status, detail).
void write_problem(httplib::Response& res, int status, const std::string& type, const std::string& title,
                   const std::string& detail, const nlohmann::json& extra = nlohmann::json::object());

// Serves `name` from `dir` if it is a plain file name (no separators, no "..") naming a regular
// file that is not a symlink, streamed from disk in chunks (Range requests handled by
// httplib; a range past the end answers 416). False when it does not qualify (nothing written).
bool serve_file(const std::string& dir, const std::string& name, const std::string& content_type,
                const httplib::Request& req, httplib::Response& res, const std::string& download_name = "");

}  // namespace colony::server
