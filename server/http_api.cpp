#include "server/http_api.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "api/job.hpp"
#include "api/runner.hpp"
#include "api/json_input.hpp"
#include "api/run_spec.hpp"
#include "api/sweep.hpp"
#include "results/picture.hpp"
#include "results/snapshot.hpp"

namespace colony::server {

namespace fs = std::filesystem;
using nlohmann::json;
using httplib::Request;
using httplib::Response;

namespace {

const std::string kOgcExceptions = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/";
const std::string kProblems = "urn:colony:problem:";

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void write_json(Response& res, int status, json body) {
  absolute_links(body);
  res.status = status;
  res.set_content(body.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
}

const char* result_type(const std::string& name) {
  auto ends = [&](const char* e) { return name.size() > 4 && name.compare(name.size() - 4, 4, e) == 0; };
  if (ends(".xmf")) return "application/xml";
  if (ends(".csv")) return "text/csv; charset=utf-8";
  if (ends("json")) return "application/json";
  return "application/x-hdf5";
}

bool valid_job_id(const std::string& s) {
  if (s.size() != 32) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

bool known_process(const std::string& id) {
  for (const auto& p : api::process_ids())
    if (p == id) return true;
  return false;
}

// Accept: does the client prefer HTML (a browser) over JSON?
bool wants_html(const Request& req) {
  if (req.has_param("f")) return req.get_param_value("f") == "html";
  const std::string a = req.get_header_value("Accept");
  const auto h = a.find("text/html"), j = a.find("application/json");
  return h != std::string::npos && (j == std::string::npos || h < j);
}

thread_local double t_request_start = 0;
thread_local std::string t_base_url;  // of the request this thread is answering (request_base_url)

// A forwarded value is used only when it is plainly a host (or a path prefix): nothing that could
// break a header or a link.
bool plain_host(const std::string& h) {
  return !h.empty() && h.size() <= 255 &&
         std::all_of(h.begin(), h.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || std::strchr(".-:[]_", c); });
}
bool plain_prefix(const std::string& p) {
  return p.size() <= 255 &&
         std::all_of(p.begin(), p.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("/-._~", c); });
}
std::string first_of_list(const std::string& v) {
  std::string f = v.substr(0, v.find(','));
  const auto a = f.find_first_not_of(" \t"), b = f.find_last_not_of(" \t");
  return a == std::string::npos ? "" : f.substr(a, b - a + 1);
}

std::string lower_case(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// An integer query parameter within [lo, hi] into `out` (left as it is when absent); false with
// a 400 naming it written when it is not one.
bool query_integer(const Request& req, Response& res, const std::string& key, long lo, long hi, long& out) {
  if (!req.has_param(key)) return true;
  const std::string v = req.get_param_value(key);
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end || x < lo || x > hi) {
    const std::string why = "must be an integer from " + std::to_string(lo) + " to " + std::to_string(hi) + " (got \"" + v + "\")";
    write_problem(res, 400, kOgcExceptions + "invalid-parameter", "Invalid parameter", key + ": " + why,
                  {{"field", key}, {"reason", why}});
    return false;
  }
  out = x;
  return true;
}

// The media type of a Content-Type value, lower case, without parameters (RFC 9110 8.3.1:
// "Application/JSON; charset=utf-8" is application/json; "application/jsonp" is not).
std::string media_type(const std::string& content_type) {
  std::string t = content_type.substr(0, content_type.find(';'));
  const auto a = t.find_first_not_of(" \t"), b = t.find_last_not_of(" \t");
  return lower_case(a == std::string::npos ? "" : t.substr(a, b - a + 1));
}

// The credentials of an Authorization header of the Bearer scheme (the scheme name is
// case-insensitive, RFC 9110 11.1), or "" for any other.
std::string bearer_token(const std::string& authorization) {
  const auto sp = authorization.find(' ');
  if (sp == std::string::npos) return "";
  if (lower_case(authorization.substr(0, sp)) != "bearer") return "";
  const auto from = authorization.find_first_not_of(' ', sp);
  return from == std::string::npos ? "" : authorization.substr(from);
}

}  // namespace

std::string request_base_url(const httplib::Request& req) {
  std::string proto = "http", host = req.get_header_value("Host"), prefix;
  // RFC 7239 Forwarded (its first element), then the X-Forwarded-* de-facto headers.
  if (req.has_header("Forwarded")) {
    std::stringstream ss(first_of_list(req.get_header_value("Forwarded")));
    std::string pair;
    while (std::getline(ss, pair, ';')) {
      const auto eq = pair.find('=');
      if (eq == std::string::npos) continue;
      const std::string k = lower_case(first_of_list(pair.substr(0, eq)));
      std::string v = first_of_list(pair.substr(eq + 1));
      if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
      if (k == "proto" && (v == "http" || v == "https")) proto = v;
      if (k == "host" && plain_host(v)) host = v;
    }
  }
  if (const std::string p = first_of_list(req.get_header_value("X-Forwarded-Proto")); p == "http" || p == "https") proto = p;
  if (const std::string h = first_of_list(req.get_header_value("X-Forwarded-Host")); plain_host(h)) host = h;
  if (const std::string p = first_of_list(req.get_header_value("X-Forwarded-Prefix")); !p.empty() && plain_prefix(p)) {
    prefix = p.front() == '/' ? p : "/" + p;
    while (!prefix.empty() && prefix.back() == '/') prefix.pop_back();
  }
  if (!plain_host(host)) host = req.local_addr.find(':') != std::string::npos ? "[" + req.local_addr + "]:" + std::to_string(req.local_port)
                                                                               : req.local_addr + ":" + std::to_string(req.local_port);
  return proto + "://" + host + prefix;
}

void absolute_links(json& j) {
  if (t_base_url.empty()) return;
  if (j.is_object()) {
    for (auto& [k, v] : j.items()) {
      if (k == "href" && v.is_string()) {
        const std::string h = v.get<std::string>();
        if (!h.empty() && h[0] == '/') v = t_base_url + h;
      } else if (k != "inputs" && k != "x-run-spec-schema") {  // schemas hold no links
        absolute_links(v);
      }
    }
  } else if (j.is_array()) {
    for (auto& v : j) absolute_links(v);
  }
}

std::vector<std::string> path_parameters(const std::string& path) {
  std::vector<std::string> names;
  for (std::size_t open = path.find('{'); open != std::string::npos; open = path.find('{', open + 1)) {
    const std::size_t close = path.find('}', open);
    if (close == std::string::npos) break;
    names.push_back(path.substr(open + 1, close - open - 1));
  }
  return names;
}

void write_problem(Response& res, int status, const std::string& type, const std::string& title,
                   const std::string& detail, const json& extra) {
  json p = {{"type", type}, {"title", title}, {"status", status}, {"detail", detail}};
  for (const auto& [k, v] : extra.items()) p[k] = v;
  res.status = status;
  // replace: a path or value with invalid UTF-8 must not make dump() throw (outside a handler,
  // in httplib's error path, that would terminate the process).
  res.set_content(p.dump(-1, ' ', false, json::error_handler_t::replace), "application/problem+json");
}

Service::Service(JobStore& store, EventHub& hub, Executor& pool, ServiceOptions opt, Logger log)
    : store_(store), hub_(hub), pool_(pool), opt_(std::move(opt)), log_(std::move(log)), started_(now_seconds()) {
  build_routes();
}

json Service::status_info(const JobRecord& r) const {
  const std::string self = "/jobs/" + r.id;
  json links = json::array({{{"href", self}, {"rel", "self"}, {"type", "application/json"}, {"title", "this job"}},
                            {{"href", self + "/events"}, {"rel", "monitor"}, {"type", "text/event-stream"},
                             {"title", "live progress and metrics (Server-Sent Events)"}},
                            {{"href", self + "?f=html"}, {"rel", "alternate"}, {"type", "text/html"},
                             {"title", "the job page: the colony at every snapshot, charts of the observables"}},
                            {{"href", self + "/frames"}, {"rel", "related"}, {"type", "application/json"},
                             {"title", "snapshots so far, with links to their pictures"}}});
  if (is_final_status(r.status) && !r.result_file.empty()) {
    links.push_back({{"href", self + "/results"}, {"rel", "http://www.opengis.net/def/rel/ogc/1.0/results"},
                     {"type", "application/json"}, {"title", "results"}});
    links.push_back({{"href", self + "/results/result.h5"}, {"rel", "enclosure"}, {"type", "application/x-hdf5"},
                     {"title", "result file (HDF5)"}});
  }
  json s = {{"jobID", r.id},
            {"processID", r.process},
            {"type", "process"},
            {"status", r.status},
            {"message", r.message},
            {"created", r.created},
            {"updated", r.updated},
            {"progress", static_cast<int>(std::floor(std::clamp(r.progress, 0.0, 100.0)))},
            {"links", links}};
  if (!r.started.empty()) s["started"] = r.started;
  if (!r.finished.empty()) s["finished"] = r.finished;
  if (!r.progress_detail.is_null()) s["progress_detail"] = r.progress_detail;
  if (!r.metrics.is_null()) s["metrics"] = r.metrics;
  if (r.cancel_requested && !is_final_status(r.status)) s["message"] = "cancel requested";
  s["attempts"] = r.attempts;
  if (!r.checkpoint.is_null()) s["checkpoint"] = r.checkpoint;
  if (r.process == kSweepProcess) {
    // A sweep has no snapshots or events of its own: its runs have.
    s["links"] = json::array({links[0]});
    s["links"].push_back({{"href", "/jobs?sweep=" + r.id + "&limit=10000"}, {"rel", "item"}, {"type", "application/json"},
                          {"title", "the runs of this sweep"}});
    s["links"].push_back({{"href", self + "/results"}, {"rel", "http://www.opengis.net/def/rel/ogc/1.0/results"},
                          {"type", "application/json"}, {"title", "summary (per run and over seeds)"}});
    s["links"].push_back({{"href", self + "/results/summary.csv"}, {"rel", "enclosure"}, {"type", "text/csv"},
                          {"title", "one row per run: axes, seed, status, observables"}});
    if (r.spec_resolved.is_object()) s["sweep"] = {{"runs", r.spec_resolved.value("runs", 0)}, {"points", r.spec_resolved.value("points", 0)},
                                                   {"axes", r.spec_resolved.value("axes", json::array())},
                                                   {"seeds", r.spec_resolved.value("seeds", 1)}};
    s.erase("attempts");
  }
  if (!r.sweep.empty()) {
    s["sweep"] = {{"jobID", r.sweep}, {"index", r.sweep_index}};
    s["links"].push_back({{"href", "/jobs/" + r.sweep}, {"rel", "up"}, {"type", "application/json"}, {"title", "the sweep this run is part of"}});
  }
  if (!r.executor_ref.empty()) s["executor"] = r.executor_ref;
  if (!r.parent.empty()) {
    s["continues"] = r.parent;
    s["links"].push_back({{"href", "/jobs/" + r.parent}, {"rel", "related"}, {"type", "application/json"},
                          {"title", "the job this one continues"}});
  }
  return s;
}

void Service::build_routes() {
  auto bind = [this](void (Service::*m)(const Request&, Response&)) {
    return [this, m](const Request& q, Response& s) { (this->*m)(q, s); };
  };
  routes_ = {
      {"GET", "/", "getLandingPage", "Landing page: links (JSON), or the jobs page for a browser", {200}, bind(&Service::landing)},
      {"GET", "/conformance", "getConformanceClasses", "Conformance classes implemented", {200}, bind(&Service::conformance)},
      {"GET", "/api", "getAPIDefinition", "This OpenAPI 3 document", {200}, bind(&Service::api_doc)},
      {"GET", "/processes", "getProcesses", "The processes (one per scene); limit (default 10) and offset", {200, 400}, bind(&Service::processes)},
      {"GET", "/processes/{processID}", "getProcessDescription", "A process and its inputs (the run spec's JSON Schema)", {200, 404}, bind(&Service::process)},
      {"POST", "/processes/{processID}/execution", "execute", "Submit a run: body {\"inputs\": run spec} or the run spec itself", {201, 400, 404, 411, 413, 415, 429, 503, 507}, bind(&Service::execute)},
      {"GET", "/jobs", "getJobs", "Jobs, newest first: type, processID, status, datetime, minDuration, maxDuration, limit (default 10, at most 10000), paging links", {200, 400}, bind(&Service::jobs)},
      {"GET", "/jobs/{jobID}", "getStatus", "Status, progress and latest metrics of a job", {200, 404}, bind(&Service::job)},
      {"DELETE", "/jobs/{jobID}", "dismiss", "Cancel a queued or running job (partial result kept) or remove a finished one's results", {200, 404}, bind(&Service::dismiss)},
      {"POST", "/jobs/{jobID}/continuation", "continueJob", "Continue a finished job: body {\"stop\": new stop condition}; a new job whose result starts where this one's ended", {201, 400, 404, 409, 411, 413, 415, 429, 503, 507}, bind(&Service::continuation)},
      {"GET", "/jobs/{jobID}/results", "getResults", "Links to the result files of a finished job (a failed one: an exception)", {200, 404, 500}, bind(&Service::results)},
      {"GET", "/jobs/{jobID}/results/{resultName}", "getResult", "A result file, streamed, with Range support", {200, 206, 404, 416}, bind(&Service::result_file)},
      {"GET", "/jobs/{jobID}/frames", "getJobFrames", "The job's snapshots so far (index, time, step) and links to their pictures", {200, 404, 503}, bind(&Service::frames)},
      {"GET", "/jobs/{jobID}/frames/{frame}", "getJobFrame", "A picture of snapshot N: N.png or N.svg (last.png: the newest); color (growth, nutrient, orientation, frozen, lineage), width (200-2000 px), field (true/false)", {200, 400, 404, 503}, bind(&Service::frame)},
      {"GET", "/jobs/{jobID}/observables", "getJobObservables", "Every metrics sample so far as columns (time, front_position, roughness, speed, cells, ...); after: only samples after that number", {200, 400, 404}, bind(&Service::observables)},
      {"GET", "/jobs/{jobID}/events", "getJobEvents", "Server-Sent Events: status, progress and metrics; ends after the final status", {200, 404, 503}, bind(&Service::events)},
      {"GET", "/health", "getHealth", "Liveness (never needs the token)", {200}, bind(&Service::health)},
      {"GET", "/ready", "getReadiness", "Readiness: 503 while draining or when the job store does not answer", {200, 503}, bind(&Service::ready)},
      {"GET", "/metrics", "getMetrics", "Prometheus text format", {200}, bind(&Service::prometheus)},
      {"GET", "/web/{asset}", "getWebAsset", "Static files of the jobs page", {200, 404}, bind(&Service::web_asset)},
  };
}

void Service::install(httplib::Server& svr) {
  for (const Route& r : routes_) {
    // {name} -> one path segment. httplib matches the decoded path, so an encoded slash is a
    // slash here and can never be part of a segment.
    std::string pattern = r.path;
    for (const auto& name : path_parameters(r.path)) {
      const std::string placeholder = "{" + name + "}";
      pattern.replace(pattern.find(placeholder), placeholder.size(), "([^/]+)");
    }
    auto h = r.handler;
    auto wrapped = [this, h](const Request& q, Response& s) {
      try {
        h(q, s);
      } catch (const std::exception& e) {
        log_(std::string("internal error: ") + e.what());
        write_problem(s, 500, kProblems + "internal", "Internal Server Error", e.what());
      }
    };
    if (r.method == "GET") svr.Get(pattern, wrapped);
    else if (r.method == "POST") svr.Post(pattern, wrapped);
    else if (r.method == "DELETE") svr.Delete(pattern, wrapped);
  }
  svr.set_payload_max_length(opt_.max_body_bytes);
  svr.set_pre_routing_handler([this](const Request& req, Response& res) {
    t_request_start = now_seconds();
    t_base_url = request_base_url(req);
    // Byte ranges are serve_file's alone (it reads the Range header itself): httplib would
    // otherwise slice the body of any answer, JSON included, and call it 200.
    const_cast<Request&>(req).ranges.clear();
    // After authentication, before httplib reads the body (it would parse a multipart one
    // itself): a body this API cannot take is refused here.
    auto check_body = [&]() {
      if (req.method == "POST" && req.has_header("Content-Type") &&
          media_type(req.get_header_value("Content-Type")) != "application/json") {
        write_problem(res, 415, kProblems + "unsupported-media-type", "Unsupported Media Type",
                      "the body must be application/json (got " + req.get_header_value("Content-Type") + ")");
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    };
    if (opt_.token.empty() || req.path == "/health") return check_body();
    // The token as a bearer header (API clients), ?access_token= (RFC 6750; a browser's first
    // visit) or the cookie that visit sets (the page's own assets and event streams).
    const std::string auth = req.get_header_value("Authorization");
    std::string cookie;
    {
      const std::string all = req.get_header_value("Cookie");
      const std::string key = "colonyd_token=";
      auto p = all.find(key);
      while (p != std::string::npos && p > 0 && all[p - 1] != ' ' && all[p - 1] != ';') p = all.find(key, p + 1);
      if (p != std::string::npos) {
        const auto end = all.find(';', p);
        const auto from = p + key.size();
        cookie = all.substr(from, end == std::string::npos ? std::string::npos : end - from);
      }
    }
    const bool by_query = req.has_param("access_token");
    const std::string bearer = bearer_token(auth);
    const std::string given = !bearer.empty() ? bearer : by_query ? req.get_param_value("access_token") : cookie;
    // Constant-time comparison: the time taken does not tell how much of a guess was right.
    unsigned diff = given.size() != opt_.token.size();
    for (std::size_t i = 0; i < given.size(); ++i) diff |= static_cast<unsigned>(given[i] ^ opt_.token[i % opt_.token.size()]);
    if (diff == 0) {
      if (by_query && cookie != given)
        res.set_header("Set-Cookie", "colonyd_token=" + given + "; Path=/; HttpOnly; SameSite=Strict");
      return check_body();
    }
    res.set_header("WWW-Authenticate", "Bearer realm=\"colonyd\"");
    write_problem(res, 401, kProblems + "unauthorized", "Unauthorized",
                  given.empty() ? "this server needs a token (Authorization: Bearer TOKEN; in a browser, open /?access_token=TOKEN once)"
                                : "the bearer token is not valid");
    return httplib::Server::HandlerResponse::Handled;
  });
  svr.set_error_handler(httplib::Server::HandlerWithResponse([](const Request& req, Response& res) {
    if (!res.body.empty() || res.status < 400) return httplib::Server::HandlerResponse::Unhandled;
    if (res.status == 404)
      write_problem(res, 404, kProblems + "not-found", "Not Found", "no resource at " + req.method + " " + req.path);
    else if (res.status == 413)
      write_problem(res, 413, kProblems + "payload-too-large", "Payload Too Large",
                    "the request body is larger than the server's limit (--max-body-bytes)");
    else
      write_problem(res, res.status, kProblems + "http-" + std::to_string(res.status),
                    "HTTP " + std::to_string(res.status), "");
    return httplib::Server::HandlerResponse::Handled;
  }));
  svr.set_exception_handler([this](const Request&, Response& res, std::exception_ptr ep) {
    std::string what = "unknown exception";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    log_("internal error: " + what);
    write_problem(res, 500, kProblems + "internal", "Internal Server Error", what);
  });
  svr.set_logger([this](const Request& req, const Response& res) {
    count_request(res.status);
    const double ms = t_request_start > 0 ? 1e3 * (now_seconds() - t_request_start) : 0;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.1f ms", ms);
    std::string target = req.path;
    if (!req.params.empty()) {
      target += "?";
      bool first = true;
      for (const auto& [k, v] : req.params) {
        if (!first) target += "&";
        first = false;
        target += k + "=" + (k == "access_token" ? std::string("***") : v);
      }
    }
    // The decoded path and parameters may hold any byte: control characters are escaped, so a
    // request cannot write a line of its own into the log.
    std::string safe;
    for (unsigned char ch : target) {
      if (ch < 0x20 || ch == 0x7f) {
        char e[8];
        std::snprintf(e, sizeof e, "\\x%02x", ch);
        safe += e;
      } else {
        safe.push_back(static_cast<char>(ch));
      }
    }
    log_(req.method + " " + safe + " " + std::to_string(res.status) + " " + std::to_string(res.body.size()) +
         " B " + buf + " " + req.remote_addr);
  });
}

void Service::count_request(int status) {
  std::lock_guard lock(counts_mu_);
  ++requests_by_code_[status];
}

std::optional<JobRecord> Service::find_job(const Request& req, Response& res) {
  const std::string id = req.matches[1];
  std::optional<JobRecord> r;
  if (valid_job_id(id)) r = store_.get(id);
  if (!r) write_problem(res, 404, kOgcExceptions + "no-such-job", "No such job", "there is no job " + id);
  return r;
}

void Service::landing(const Request& req, Response& res) {
  if (wants_html(req)) {
    if (!serve_file(opt_.web_dir, "index.html", "text/html; charset=utf-8", req, res))
      write_problem(res, 404, kProblems + "not-found", "Not Found", "the jobs page is not installed (--web-dir)");
    return;
  }
  write_json(res, 200,
             {{"title", "colonyd: growing bacterial colonies (Farrell et al., PRL 2013)"},
              {"description", "Run the colony model as OGC API - Processes jobs; results as HDF5."},
              {"links", json::array({{{"href", "/"}, {"rel", "self"}, {"type", "application/json"}},
                                     {{"href", "/api"}, {"rel", "service-desc"}, {"type", "application/vnd.oai.openapi+json;version=3.0"}},
                                     {{"href", "/conformance"}, {"rel", "http://www.opengis.net/def/rel/ogc/1.0/conformance"}, {"type", "application/json"}},
                                     {{"href", "/processes"}, {"rel", "http://www.opengis.net/def/rel/ogc/1.0/processes"}, {"type", "application/json"}},
                                     {{"href", "/jobs"}, {"rel", "http://www.opengis.net/def/rel/ogc/1.0/job-list"}, {"type", "application/json"}},
                                     {{"href", "/?f=html"}, {"rel", "alternate"}, {"type", "text/html"}, {"title", "the jobs page"}}})}});
}

void Service::conformance(const Request&, Response& res) {
  const std::string b = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/";
  write_json(res, 200, {{"conformsTo", {b + "core", b + "json", b + "job-list", b + "dismiss", b + "oas30"}}});
}

void Service::api_doc(const Request& req, Response& res) {
  json doc = openapi();
  doc["servers"] = json::array({{{"url", request_base_url(req)}}});
  res.status = 200;
  res.set_content(doc.dump(2), "application/vnd.oai.openapi+json;version=3.0");
}

namespace {

// RFC 3339 date-time to the store's form (UTC, milliseconds: 2026-12-18T13:02:44.056Z), or "".
std::string canonical_time(const std::string& v) {
  int Y, M, D, h, m, sec, n = 0;
  if (std::sscanf(v.c_str(), "%4d-%2d-%2d%*1[Tt ]%2d:%2d:%2d%n", &Y, &M, &D, &h, &m, &sec, &n) != 6 || n != 19) return "";
  std::size_t p = 19;
  double frac = 0;
  if (p < v.size() && v[p] == '.') {
    std::size_t q = p + 1;
    while (q < v.size() && std::isdigit(static_cast<unsigned char>(v[q]))) ++q;
    if (q == p + 1) return "";
    frac = std::stod("0" + v.substr(p, q - p));
    p = q;
  }
  long offset = 0;
  if (p < v.size() && (v[p] == 'Z' || v[p] == 'z')) {
    ++p;
  } else if (p + 6 == v.size() && (v[p] == '+' || v[p] == '-') && v[p + 3] == ':') {
    int oh = 0, om = 0;
    if (std::sscanf(v.c_str() + p + 1, "%2d:%2d", &oh, &om) != 2) return "";
    offset = (v[p] == '+' ? 1 : -1) * (oh * 3600L + om * 60L);
    p += 6;
  } else {
    return "";
  }
  if (p != v.size() || M < 1 || M > 12 || D < 1 || D > 31 || h > 23 || m > 59 || sec > 60) return "";
  std::tm tm{};
  tm.tm_year = Y - 1900; tm.tm_mon = M - 1; tm.tm_mday = D; tm.tm_hour = h; tm.tm_min = m; tm.tm_sec = sec;
  const std::time_t t = timegm(&tm) - offset;
  std::tm u{};
  gmtime_r(&t, &u);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", u.tm_year + 1900, u.tm_mon + 1, u.tm_mday, u.tm_hour,
                u.tm_min, u.tm_sec, std::clamp(static_cast<int>(frac * 1000), 0, 999));
  return buf;
}

// The request's query again, with `drop` left out and `add` appended (for paging links).
std::string query_with(const Request& req, const std::vector<std::string>& drop, const std::string& add) {
  std::string q;
  auto append = [&q](const std::string& part) {
    q += q.empty() ? '?' : '&';
    q += part;
  };
  for (const auto& [k, v] : req.params) {
    if (k == "access_token" || std::find(drop.begin(), drop.end(), k) != drop.end()) continue;
    append(httplib::detail::encode_query_param(k) + "=" + httplib::detail::encode_query_param(v));
  }
  if (!add.empty()) append(add);
  return q;
}

}  // namespace

void Service::processes(const Request& req, Response& res) {
  // limit (default 10, at most 10000) and offset, with next / prev links.
  long limit = 10, offset = 0;
  if (!query_integer(req, res, "limit", 1, 10000, limit) || !query_integer(req, res, "offset", 0, 1000000, offset)) return;
  for (const auto& [k, v] : req.params)
    if (k != "limit" && k != "offset" && k != "access_token" && k != "f") {
      write_problem(res, 400, kOgcExceptions + "invalid-parameter", "Invalid parameter",
                    "unknown query parameter " + k + " (known: limit, offset)", {{"field", k}, {"reason", "unknown"}});
      return;
    }
  const auto ids = api::process_ids();
  json list = json::array();
  for (long i = offset; i < static_cast<long>(ids.size()) && i < offset + limit; ++i) list.push_back(api::process_summary(ids[static_cast<std::size_t>(i)]));
  json links = json::array({{{"href", "/processes" + query_with(req, {}, "")}, {"rel", "self"}, {"type", "application/json"}}});
  if (offset + limit < static_cast<long>(ids.size()))
    links.push_back({{"href", "/processes" + query_with(req, {"offset"}, "offset=" + std::to_string(offset + limit))},
                     {"rel", "next"}, {"type", "application/json"}});
  if (offset > 0)
    links.push_back({{"href", "/processes" + query_with(req, {"offset"}, "offset=" + std::to_string(std::max(0L, offset - limit)))},
                     {"rel", "prev"}, {"type", "application/json"}});
  write_json(res, 200, {{"processes", list}, {"links", links}});
}

namespace {
// The process named by the path, or false with a 404 no-such-process written.
bool require_process(const std::string& id, httplib::Response& res) {
  if (known_process(id)) return true;
  write_problem(res, 404, kOgcExceptions + "no-such-process", "No such process",
                "there is no process \"" + id + "\" (GET /processes lists them)");
  return false;
}
}  // namespace

namespace {
// A store insertion, or the answer when it cannot be made: a full queue (429) or disk (507).
template <class Insert>
std::optional<JobRecord> accepted_or_refused(Response& res, const std::string& what, Insert&& insert) {
  try {
    return insert();
  } catch (const QueueFull& e) {
    res.set_header("Retry-After", "10");
    write_problem(res, 429, kProblems + "queue-full", "Too Many Requests", std::string("the queue is full: ") + e.what());
  } catch (const StoreFull& e) {
    res.set_header("Retry-After", "60");
    write_problem(res, 507, kProblems + "insufficient-storage", "Insufficient Storage",
                  "the " + what + " was not accepted: " + e.what());
  }
  return std::nullopt;
}

// A bad spec (run, sweep, continuation): 400 naming the field, or malformed JSON.
void write_spec_error(Response& res, const api::SpecError& e, const std::string& title) {
  if (e.rule() == api::kMalformedJson)
    write_problem(res, 400, kProblems + "malformed-json", "Malformed JSON", "the body is not valid JSON: " + e.reason());
  else
    write_problem(res, 400, kOgcExceptions + "invalid-parameter", title, e.what(), {{"field", e.path()}, {"reason", e.reason()}});
}
}  // namespace

void Service::process(const Request& req, Response& res) {
  const std::string id = req.matches[1];
  if (require_process(id, res)) write_json(res, 200, api::process_description(id));
}

void Service::execute(const Request& req, Response& res) {
  const std::string pid = req.matches[1];
  if (!require_process(pid, res)) return;
  if (draining_) {
    res.set_header("Retry-After", "30");
    write_problem(res, 503, kProblems + "shutting-down", "Service Unavailable", "the daemon is shutting down; submit again after it restarts");
    return;
  }
  if (pid == kSweepProcess) return execute_sweep(req, res);
  api::ResolvedSpec spec;
  try {
    const json body = api::parse_json(req.body);
    spec = api::resolve_execute_request(body, pid, opt_.limits);
  } catch (const api::SpecError& e) {
    write_spec_error(res, e, "Invalid run spec");
    return;
  }
  const auto inserted = accepted_or_refused(res, "job", [&] { return store_.insert(pid, spec.given, spec.resolved, opt_.max_queued); });
  if (!inserted) return;
  const JobRecord& r = *inserted;
  log_("job " + r.id + " " + pid + ": submitted -> accepted");
  // Every job runs asynchronously; a client that asks for that is told it was honoured.
  {
    std::stringstream ss(lower_case(req.get_header_value("Prefer")));
    std::string token;
    while (std::getline(ss, token, ',')) {
      token = first_of_list(token.substr(0, token.find(';')));
      if (token == "respond-async") res.set_header("Preference-Applied", "respond-async");
    }
  }
  pool_.notify();
  res.set_header("Location", t_base_url + "/jobs/" + r.id);
  write_json(res, 201, status_info(r));
}

void Service::execute_sweep(const Request& req, Response& res) {
  // Every run's spec is resolved and checked before anything is queued; one bad run rejects
  // the sweep, naming the run and the field.
  api::Sweep sweep;
  try {
    const json body = api::parse_json(req.body);
    api::SweepLimits sl;
    sl.max_children = opt_.max_sweep_runs;
    sweep = api::resolve_sweep_request(body, opt_.limits, sl);
  } catch (const api::SpecError& e) {
    write_spec_error(res, e, "Invalid sweep spec");
    return;
  }
  std::vector<NewChild> children;
  children.reserve(sweep.children.size());
  for (const auto& c : sweep.children) children.push_back({sweep.scene, c.spec.given, c.spec.resolved});
  const auto inserted =
      accepted_or_refused(res, "sweep", [&] { return store_.insert_sweep(sweep.given, sweep.resolved, children, opt_.max_queued); });
  if (!inserted) return;
  const JobRecord& r = *inserted;
  log_("job " + r.id + " sweep: submitted -> accepted (" + std::to_string(children.size()) + " runs of " + sweep.scene + ")");
  pool_.notify();
  res.set_header("Location", t_base_url + "/jobs/" + r.id);
  write_json(res, 201, status_info(r));
}

void Service::continuation(const Request& req, Response& res) {
  auto parent = find_job(req, res);
  if (!parent) return;
  if (draining_) {
    res.set_header("Retry-After", "30");
    write_problem(res, 503, kProblems + "shutting-down", "Service Unavailable", "the daemon is shutting down; submit again after it restarts");
    return;
  }
  if (!is_final_status(parent->status) || parent->result_file.empty()) {
    write_problem(res, 409, kProblems + "not-finished", "Conflict",
                  "job " + parent->id + " is " + parent->status + (parent->result_file.empty() ? " with no result file" : "") +
                      ": only a finished job's result can be continued");
    return;
  }
  api::ResolvedSpec spec;
  json stop;
  try {
    const json body = api::parse_json(req.body);
    if (!body.is_object()) throw api::SpecError("", "the request body must be a JSON object: {\"stop\": {...}}");
    for (const auto& [k, v] : body.items())
      if (k != "stop") throw api::SpecError(k, "unknown member (a continuation takes only stop, the new stop condition)");
    if (!body.contains("stop")) throw api::SpecError("stop", "required: the new stop condition, e.g. {\"time\": 10}");
    stop = body["stop"];
    spec = api::continuation_spec(parent->result_file, stop, opt_.limits);
  } catch (const api::SpecError& e) {
    write_spec_error(res, e, "Invalid continuation");
    return;
  } catch (const std::exception& e) {
    // The parent's file holds no state to go on from (an unstable run, or an older file).
    write_problem(res, 409, kProblems + "no-final-state", "Conflict", std::string("cannot continue: ") + e.what());
    return;
  }
  const auto inserted = accepted_or_refused(
      res, "job", [&] { return store_.insert(parent->process, {{"stop", stop}}, spec.resolved, opt_.max_queued, parent->id); });
  if (!inserted) return;
  const JobRecord& r = *inserted;
  log_("job " + r.id + " " + r.process + ": continuation of " + parent->id + " -> accepted");
  pool_.notify();
  res.set_header("Location", t_base_url + "/jobs/" + r.id);
  write_json(res, 201, status_info(r));
}

void Service::jobs(const Request& req, Response& res) {
  // OGC API - Processes 1.0, job list: type, processID, status, datetime (on created),
  // minDuration and maxDuration (seconds from started to finished, or to now while running),
  // limit (default 10, at most 10000); before / after are this server's paging cursors.
  static const std::vector<std::string> known = {"type", "processID", "status", "datetime", "minDuration", "maxDuration",
                                                 "limit", "before", "after", "sweep", "access_token", "f"};
  for (const auto& [k, v] : req.params) {
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      write_problem(res, 400, kOgcExceptions + "invalid-parameter", "Invalid parameter",
                    "unknown query parameter " + k + " (known: type, processID, status, datetime, minDuration, maxDuration, limit, before, after, sweep)",
                    {{"field", k}, {"reason", "unknown"}});
      return;
    }
  }
  auto invalid = [&](const std::string& key, const std::string& why) {
    write_problem(res, 400, kOgcExceptions + "invalid-parameter", "Invalid parameter", key + ": " + why,
                  {{"field", key}, {"reason", why}});
  };
  auto values = [&](const std::string& key) {
    std::vector<std::string> out;
    for (std::size_t i = 0; i < req.get_param_value_count(key); ++i) {
      std::stringstream ss(req.get_param_value(key, i));
      std::string item;
      while (std::getline(ss, item, ',')) if (!item.empty()) out.push_back(item);
    }
    return out;
  };
  JobFilter f;
  for (const auto& t : values("type"))
    if (t != "process") return invalid("type", "\"" + t + "\" is not a job type of this server (process)");
  for (const auto& s : values("status")) {
    if (!is_known_status(s)) return invalid("status", "\"" + s + "\" is not one of accepted, running, successful, failed, dismissed");
    f.status.push_back(s);
  }
  for (const auto& p : values("processID")) {
    if (!known_process(p)) return invalid("processID", "no process \"" + p + "\"");
    f.process.push_back(p);
  }
  if (req.has_param("sweep")) {
    // sweep=none: jobs that are not runs of a sweep (the jobs page's rows); sweep=ID: its runs.
    const std::string v = req.get_param_value("sweep");
    if (v == "none") f.sweep = "";
    else if (valid_job_id(v)) f.sweep = v;
    else return invalid("sweep", "must be a sweep's job id or \"none\" (got \"" + v + "\")");
  }
  if (req.has_param("datetime")) {
    const std::string v = req.get_param_value("datetime");
    const auto slash = v.find('/');
    if (slash == std::string::npos) {
      f.created_min = f.created_max = canonical_time(v);
      if (f.created_min.empty()) return invalid("datetime", "not an RFC 3339 date-time or interval (got \"" + v + "\")");
    } else {
      const std::string a = v.substr(0, slash), b = v.substr(slash + 1);
      if ((a.empty() || a == "..") && (b.empty() || b == ".."))
        return invalid("datetime", "an interval needs at least one end (got \"" + v + "\")");
      if (!a.empty() && a != ".." && (f.created_min = canonical_time(a)).empty())
        return invalid("datetime", "the interval's start is not an RFC 3339 date-time (got \"" + a + "\")");
      if (!b.empty() && b != ".." && (f.created_max = canonical_time(b)).empty())
        return invalid("datetime", "the interval's end is not an RFC 3339 date-time (got \"" + b + "\")");
      if (!f.created_min.empty() && !f.created_max.empty() && f.created_max < f.created_min)
        return invalid("datetime", "the interval ends before it starts");
    }
  }
  auto integer = [&](const char* key, long lo, long hi, long& out) { return query_integer(req, res, key, lo, hi, out); };
  long limit = 10, before = 0, after = 0, min_d = -1, max_d = -1;
  if (!integer("limit", 1, 10000, limit) || !integer("before", 1, 1L << 62, before) || !integer("after", 1, 1L << 62, after) ||
      !integer("minDuration", 0, 1L << 40, min_d) || !integer("maxDuration", 0, 1L << 40, max_d))
    return;
  if (before && after) return invalid("after", "give before or after, not both");
  if (min_d >= 0) f.min_duration = static_cast<double>(min_d);
  if (max_d >= 0) f.max_duration = static_cast<double>(max_d);
  f.limit = static_cast<int>(limit) + 1;  // one more: is there a next page?
  f.before_seq = before;
  f.after_seq = after;
  auto rows = store_.list(f);
  bool more_after_last = false, more_before_first = false;
  if (static_cast<long>(rows.size()) > limit) {
    // The page is `limit` rows; the extra one says there is more on the side paged towards.
    if (after) rows.erase(rows.begin()); else rows.pop_back();
    (after ? more_before_first : more_after_last) = true;
  }
  if (!rows.empty()) {
    // The other side: is anything newer than the first row (or older than the last)?
    JobFilter g = f;
    g.limit = 1;
    if (after) {
      g.after_seq = 0;
      g.before_seq = rows.back().seq;
      more_after_last = !store_.list(g).empty();
    } else if (before) {
      g.before_seq = 0;
      g.after_seq = rows.front().seq;
      more_before_first = !store_.list(g).empty();
    }
  }
  json list = json::array();
  for (const auto& r : rows) list.push_back(status_info(r));
  json links = json::array({{{"href", "/jobs" + query_with(req, {}, "")}, {"rel", "self"}, {"type", "application/json"}}});
  if (more_after_last)
    links.push_back({{"href", "/jobs" + query_with(req, {"before", "after"}, "before=" + std::to_string(rows.back().seq))},
                     {"rel", "next"}, {"type", "application/json"}});
  if (more_before_first)
    links.push_back({{"href", "/jobs" + query_with(req, {"before", "after"}, "after=" + std::to_string(rows.front().seq))},
                     {"rel", "prev"}, {"type", "application/json"}});
  write_json(res, 200, {{"jobs", list}, {"links", links}});
}

void Service::job(const Request& req, Response& res) {
  if (wants_html(req)) {  // the job page; its script reads this same URL as JSON
    if (!find_job(req, res)) return;
    if (!serve_file(opt_.web_dir, "job.html", "text/html; charset=utf-8", req, res))
      write_problem(res, 404, kProblems + "not-found", "Not Found", "the job page is not installed (--web-dir)");
    return;
  }
  if (auto r = find_job(req, res)) {
    json s = status_info(*r);
    if (r->process == kSweepProcess) {
      // Its runs, by index: each an ordinary job.
      json runs = json::array();
      for (const auto& c : store_.sweep_children(r->id))
        runs.push_back({{"index", c.sweep_index}, {"jobID", c.id}, {"status", c.status},
                        {"progress", static_cast<int>(std::floor(std::clamp(c.progress, 0.0, 100.0)))},
                        {"href", "/jobs/" + c.id}});
      s["runs"] = runs;
    }
    write_json(res, 200, s);
  }
}

std::string Service::snapshot_file(const JobRecord& r, Response& res, int& frames) {
  frames = -1;
  if (is_final_status(r.status)) {
    if (!r.result_file.empty() && fs::exists(r.result_file)) return r.result_file;
  } else if (const std::string live = pool_.live_file(r.id, &frames); !live.empty() && fs::exists(live)) {
    return live;
  } else if (const fs::path done = fs::path(WorkerPool::job_dir(opt_.data_dir, r.id)) / "result.h5"; fs::exists(done)) {
    // Between the run's end (the file renamed into place) and the store's final status (a
    // dismiss, a drain): the committed file, whole.
    frames = -1;
    return done.string();
  }
  write_problem(res, 404, kProblems + "no-snapshots", "No snapshots yet",
                "job " + r.id + " is " + r.status + (is_final_status(r.status) ? " and its result is gone" : " and has no snapshot to show yet"));
  return {};
}

void Service::frames(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  int readable = -1;
  const std::string file = snapshot_file(*r, res, readable);
  if (file.empty()) return;
  try {
    const results::ResultFile rf(file);
    const int n = readable < 0 ? rf.frames() : std::min(readable, rf.frames());
    json list = json::array();
    const std::string base = "/jobs/" + r->id + "/frames/";
    for (int k = 0; k < n; ++k)
      list.push_back({{"index", k}, {"time", rf.times()[static_cast<std::size_t>(k)]}, {"step", rf.steps()[static_cast<std::size_t>(k)]},
                      {"href", base + std::to_string(k) + ".png"}});
    // Colours are of cells: a continuum scene has none.
    const json colors = rf.info().dimension > 0 ? json(results::color_names()) : json::array();
    write_json(res, 200, {{"jobID", r->id}, {"scene", rf.info().scene}, {"final", is_final_status(r->status)},
                          {"colors", colors}, {"frames", list},
                          {"links", json::array({{{"href", base + "last.png"}, {"rel", "preview"}, {"type", "image/png"},
                                                  {"title", "the newest snapshot"}}})}});
  } catch (const std::exception& e) {
    // The file being written may be between two states for a moment (or just renamed).
    write_problem(res, 503, kProblems + "busy", "Service Unavailable", std::string("the snapshots cannot be read right now: ") + e.what(),
                  {{"retryAfter", 1}});
    res.set_header("Retry-After", "1");
  }
}

void Service::frame(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  // {frame}: N.png, N.svg, last.png, last.svg.
  const std::string name = req.matches[2];
  const auto dot = name.rfind('.');
  const std::string stem = dot == std::string::npos ? name : name.substr(0, dot);
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot + 1);
  if (ext != "png" && ext != "svg") {
    write_problem(res, 404, kProblems + "no-such-frame", "No such frame", "a frame is N.png or N.svg (or last.png), not \"" + name + "\"");
    return;
  }
  int index = -1;
  if (stem != "last") {
    if (stem.empty() || stem.size() > 7 || !std::all_of(stem.begin(), stem.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      write_problem(res, 404, kProblems + "no-such-frame", "No such frame", "a frame is N.png or N.svg (or last.png), not \"" + name + "\"");
      return;
    }
    index = std::stoi(stem);
  }
  results::PictureOptions opt;
  if (req.has_param("color") && !results::parse_color(req.get_param_value("color"), opt.color)) {
    write_problem(res, 400, kProblems + "bad-parameter", "Bad Request",
                  "color: must be growth, nutrient, orientation, frozen or lineage (got \"" + req.get_param_value("color") + "\")",
                  {{"field", "color"}});
    return;
  }
  if (req.has_param("width")) {
    const std::string w = req.get_param_value("width");
    if (w.empty() || w.size() > 4 || !std::all_of(w.begin(), w.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
        std::stoi(w) < 200 || std::stoi(w) > 2000) {
      write_problem(res, 400, kProblems + "bad-parameter", "Bad Request", "width: must be an integer from 200 to 2000 (pixels), got \"" + w + "\"",
                    {{"field", "width"}});
      return;
    }
    opt.width = std::stoi(w);
  }
  if (req.has_param("field")) {
    const std::string f = req.get_param_value("field");
    if (f != "true" && f != "false") {
      write_problem(res, 400, kProblems + "bad-parameter", "Bad Request", "field: must be true or false (got \"" + f + "\")", {{"field", "field"}});
      return;
    }
    opt.field = f == "true";
  }
  int readable = -1;
  const std::string file = snapshot_file(*r, res, readable);
  if (file.empty()) return;
  // Each picture takes a core for a moment: at most max_renders at once.
  if (renders_.fetch_add(1) >= opt_.max_renders) {
    --renders_;
    res.set_header("Retry-After", "1");
    write_problem(res, 503, kProblems + "busy", "Service Unavailable",
                  "already drawing " + std::to_string(opt_.max_renders) + " pictures; try again in a second", {{"retryAfter", 1}});
    return;
  }
  struct Release {
    std::atomic<int>& n;
    ~Release() { --n; }
  } release{renders_};
  try {
    const results::ResultFile rf(file);
    const int n = readable < 0 ? rf.frames() : std::min(readable, rf.frames());
    if (index < 0) index = n - 1;
    if (index < 0 || index >= n) {
      write_problem(res, 404, kProblems + "no-such-frame", "No such frame",
                    "job " + r->id + " has " + std::to_string(n) + " frames (0 to " + std::to_string(n - 1) + "), not " + stem);
      return;
    }
    const bool svg = ext == "svg";
    const std::string bytes = results::render(rf.info(), rf.snapshot(index), opt, svg ? results::ImageFormat::Svg : results::ImageFormat::Png);
    res.status = 200;
    // A finished job's pictures never change; a running job's newest one does.
    res.set_header("Cache-Control", is_final_status(r->status) && stem != "last" ? "max-age=3600" : "no-cache");
    res.set_content(bytes, svg ? "image/svg+xml" : "image/png");
  } catch (const std::exception& e) {
    res.set_header("Retry-After", "1");
    write_problem(res, 503, kProblems + "busy", "Service Unavailable", std::string("the snapshot cannot be read right now: ") + e.what(),
                  {{"retryAfter", 1}});
  }
}

void Service::observables(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  std::int64_t after = 0;
  if (req.has_param("after")) {
    const std::string a = req.get_param_value("after");
    if (a.empty() || a.size() > 15 || !std::all_of(a.begin(), a.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      write_problem(res, 400, kProblems + "bad-parameter", "Bad Request", "after: must be a sample number (got \"" + a + "\")",
                    {{"field", "after"}});
      return;
    }
    after = std::stoll(a);
  }
  // Columns, as a chart wants them; at most 20000 samples per answer (ask again with after).
  constexpr int kLimit = 20000;
  const auto samples = store_.metrics_since(r->id, after, kLimit);
  json cols = json::object();
  std::int64_t last = after;
  for (const auto& [n, m] : samples) {
    for (const auto& [k, v] : m.items()) cols[k].push_back(v);
    last = n;
  }
  write_json(res, 200, {{"jobID", r->id}, {"samples", samples.size()}, {"last", last},
                        {"more", samples.size() == static_cast<std::size_t>(kLimit)}, {"columns", cols}});
}

void Service::dismiss(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  // Act on the status the store saw inside its transaction, not on the one read above: a
  // worker may have claimed (or finished) the job in between.
  std::string before;
  if (r->process == kSweepProcess) {
    std::vector<std::string> running, finished;
    r = store_.dismiss(r->id, &before, &running, &finished);
    if (!r) { find_job(req, res); return; }
    // Every run at once (one scancel for a sweep's runs in Slurm), queued ones in an executor's
    // queue too.
    std::vector<std::string> stop = running;
    if (!is_final_status(before)) stop.insert(stop.end(), finished.begin(), finished.end());
    pool_.cancel_many(stop);
    for (const auto& id : finished) {
      std::error_code ec;
      if (is_final_status(before)) fs::remove_all(WorkerPool::job_dir(opt_.data_dir, id), ec);
      else fs::remove_all(fs::path(WorkerPool::job_dir(opt_.data_dir, id)) / "result.h5.partial", ec);
      if (auto c = store_.get(id)) hub_.close(id, status_info(*c));
    }
    const double until = now_seconds() + 10;
    while (!running.empty() && !is_final_status(r->status) && now_seconds() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (auto now = store_.get(r->id)) r = now;
    }
    if (is_final_status(r->status)) hub_.close(r->id, status_info(*r));
    log_("job " + r->id + ": DELETE sweep (" + before + " -> " + r->status + "; " + std::to_string(running.size()) +
         " runs stopped, " + std::to_string(finished.size()) + " dismissed)");
    write_json(res, 200, status_info(*r));
    return;
  }
  r = store_.dismiss(r->id, &before);
  if (!r) { find_job(req, res); return; }
  if (before == kRunning) {
    pool_.cancel(r->id);
    // The worker checks the flag every step; wait briefly so the answer can say "dismissed".
    const double until = now_seconds() + 10;
    while (now_seconds() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      auto now = store_.get(r->id);
      if (now && is_final_status(now->status)) { r = now; break; }
    }
  } else if (before == kAccepted) {
    // Waiting in an executor's queue (Slurm): taken out of it.
    if (!r->executor_ref.empty()) pool_.cancel(r->id);
    // A job re-queued after an interruption may hold a work folder to resume from: no longer.
    std::error_code ec;
    fs::remove_all(fs::path(WorkerPool::job_dir(opt_.data_dir, r->id)) / "result.h5.partial", ec);
    hub_.close(r->id, status_info(*r));
  } else if (is_final_status(before) && before != kDismissed) {
    std::error_code ec;
    fs::remove_all(WorkerPool::job_dir(opt_.data_dir, r->id), ec);
    store_.set_result_file(r->id, "");
    r = store_.get(r->id);
  }
  log_("job " + r->id + ": DELETE (" + before + " -> " + r->status + ")");
  write_json(res, 200, status_info(*r));
}

void Service::sweep_result(const JobRecord& r, const std::string& name, Response& res) {
  // Made on request from the runs' records and result files: always current. Re-resolving the
  // stored sweep spec gives the same runs (resolve_sweep is deterministic and was checked at
  // submission); the daemon's limits do not change which runs a sweep has.
  api::Sweep sweep;
  try {
    api::SweepLimits sl;
    sl.max_children = 1 << 30;
    sweep = api::resolve_sweep(r.spec_given, opt_.limits, sl);
  } catch (const std::exception& e) {
    write_problem(res, 500, kProblems + "internal", "Internal Server Error", std::string("the stored sweep spec no longer resolves: ") + e.what());
    return;
  }
  std::vector<api::ChildState> states(sweep.children.size());
  for (const auto& c : store_.sweep_children(r.id)) {
    if (c.sweep_index < 0 || c.sweep_index >= static_cast<int>(states.size())) continue;
    auto& st = states[static_cast<std::size_t>(c.sweep_index)];
    st.status = c.status;
    st.job = c.id;
    st.result_file = c.result_file;
  }
  const json summary = api::sweep_summary(sweep, states);
  res.status = 200;
  res.set_header("Cache-Control", "no-cache");
  if (name == "summary.json") {
    json s = summary;
    s["jobID"] = r.id;
    s["status"] = r.status;
    res.set_content(s.dump(2) + "\n", "application/json");
  } else {
    res.set_header("Content-Disposition", "attachment; filename=\"sweep-" + r.id + "-" + name + "\"");
    res.set_content(name == "summary.csv" ? api::summary_csv(summary) : api::aggregate_csv(summary), "text/csv; charset=utf-8");
  }
}

void Service::results(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  if (r->process == kSweepProcess) {
    // A sweep's summary exists from the start: each run's row says its status.
    json doc = json::object();
    for (const auto& name : api::sweep_result_names())
      doc[name] = {{"href", "/jobs/" + r->id + "/results/" + name}, {"type", result_type(name)}};
    write_json(res, 200, doc);
    return;
  }
  if (!is_final_status(r->status)) {
    write_problem(res, 404, kOgcExceptions + "result-not-ready", "Result not ready",
                  "job " + r->id + " is " + r->status + "; results exist once it has finished");
    return;
  }
  if (r->status == kFailed) {
    // An exception, as OGC API - Processes 1.0 requires of a failed job's results; a partial
    // result file (an unstable run's last finite state, a run stopped at a limit) stays
    // downloadable by its own link.
    json extra = {{"jobID", r->id}};
    if (!r->result_file.empty())
      extra["links"] = json::array({{{"href", "/jobs/" + r->id + "/results/result.h5"}, {"rel", "enclosure"},
                                     {"type", "application/x-hdf5"}, {"title", "partial result file (HDF5)"}}});
    absolute_links(extra);
    write_problem(res, 500, kProblems + "job-failed", "Job failed", r->message, extra);
    return;
  }
  if (r->result_file.empty()) {
    write_problem(res, 404, kOgcExceptions + "no-such-job", "No results",
                  "job " + r->id + " (" + r->status + ") has no result file: " + r->message);
    return;
  }
  json doc = json::object();
  for (const auto& name : api::result_names())
    doc[name] = {{"href", "/jobs/" + r->id + "/results/" + name}, {"type", result_type(name)}};
  write_json(res, 200, doc);
}

void Service::result_file(const Request& req, Response& res) {
  auto r = find_job(req, res);
  if (!r) return;
  const std::string name = req.matches[2];
  bool known = false;
  if (r->process == kSweepProcess) {
    for (const auto& n : api::sweep_result_names()) known |= n == name;
    if (known) return sweep_result(*r, name, res);
    write_problem(res, 404, kProblems + "no-such-result", "No such result",
                  "a sweep's results are: summary.json, summary.csv, aggregate.csv (asked for \"" + name + "\")");
    return;
  }
  for (const auto& n : api::result_names()) known |= n == name;
  if (!known) {
    write_problem(res, 404, kProblems + "no-such-result", "No such result",
                  "job results are: result.h5, result.xmf (asked for \"" + name + "\")");
    return;
  }
  if (!is_final_status(r->status)) {
    write_problem(res, 404, kOgcExceptions + "result-not-ready", "Result not ready",
                  "job " + r->id + " is " + r->status + "; results exist once it has finished");
    return;
  }
  const std::string dir = WorkerPool::job_dir(opt_.data_dir, r->id);
  if (name == "result.xmf" && !r->result_file.empty()) {
    // The sidecar names the HDF5 file beside it; downloaded, that file is colony-<id>.h5.
    std::ifstream in(fs::path(dir) / name);
    if (in) {
      std::stringstream text;
      text << in.rdbuf();
      std::string xml = text.str();
      const std::string from = "result.h5:/", to = "colony-" + r->id + ".h5:/";
      for (auto p = xml.find(from); p != std::string::npos; p = xml.find(from, p + to.size())) xml.replace(p, from.size(), to);
      res.status = 200;
      res.set_header("Content-Disposition", "attachment; filename=\"colony-" + r->id + ".xmf\"");
      res.set_content(xml, "application/xml");
      return;
    }
  }
  if (r->result_file.empty() ||
      !serve_file(dir, name, result_type(name), req, res, "colony-" + r->id + (name == "result.h5" ? ".h5" : ".xmf")))
    write_problem(res, 404, kProblems + "no-such-result", "No such result", "job " + r->id + " has no " + name);
}

void Service::health(const Request&, Response& res) {
  write_json(res, 200, {{"status", "ok"}, {"ready", !draining_.load()}, {"workers", pool_.size()},
                        {"workers_busy", pool_.busy()}, {"event_streams", streams_.load()}});
}

void Service::ready(const Request&, Response& res) {
  if (draining_) {
    write_problem(res, 503, kProblems + "shutting-down", "Service Unavailable", "the daemon is draining");
    return;
  }
  try {
    const auto c = store_.count_by_status();
    write_json(res, 200, {{"status", "ready"}, {"queued", c.at(kAccepted)}});
  } catch (const std::exception& e) {
    write_problem(res, 503, kProblems + "store-unavailable", "Service Unavailable", e.what());
  }
}

void Service::prometheus(const Request&, Response& res) {
  std::ostringstream o;
  const auto counts = store_.count_by_status();
  o << "# HELP colonyd_jobs Jobs in the store by status.\n# TYPE colonyd_jobs gauge\n";
  for (const auto& [s, n] : counts) o << "colonyd_jobs{status=\"" << s << "\"} " << n << "\n";
  o << "# HELP colonyd_queue_length Accepted jobs waiting for a worker.\n# TYPE colonyd_queue_length gauge\n"
    << "colonyd_queue_length " << counts.at(kAccepted) << "\n";
  o << "# HELP colonyd_workers Worker threads.\n# TYPE colonyd_workers gauge\ncolonyd_workers " << pool_.size() << "\n";
  o << "# HELP colonyd_workers_busy Workers running a job.\n# TYPE colonyd_workers_busy gauge\ncolonyd_workers_busy "
    << pool_.busy() << "\n";
  o << "# HELP colonyd_event_streams Open Server-Sent Events streams.\n# TYPE colonyd_event_streams gauge\n"
    << "colonyd_event_streams " << streams_.load() << "\n";
  o << "# HELP colonyd_cell_steps_per_second Cell-steps per second of the running jobs (last progress).\n"
       "# TYPE colonyd_cell_steps_per_second gauge\ncolonyd_cell_steps_per_second "
    << pool_.cell_steps_per_second() << "\n";
  o << "# HELP colonyd_cell_steps_total Cells integrated over steps, all jobs since start-up.\n"
       "# TYPE colonyd_cell_steps_total counter\ncolonyd_cell_steps_total "
    << pool_.cell_steps_total() << "\n";
  o << "# HELP colonyd_http_requests_total HTTP requests answered, by status code.\n"
       "# TYPE colonyd_http_requests_total counter\n";
  {
    std::lock_guard lock(counts_mu_);
    for (const auto& [code, n] : requests_by_code_) o << "colonyd_http_requests_total{code=\"" << code << "\"} " << n << "\n";
  }
  o << "# HELP colonyd_uptime_seconds Seconds since start-up.\n# TYPE colonyd_uptime_seconds gauge\n"
    << "colonyd_uptime_seconds " << now_seconds() - started_ << "\n";
  res.status = 200;
  res.set_content(o.str(), "text/plain; version=0.0.4; charset=utf-8");
}

void Service::web_asset(const Request& req, Response& res) {
  const std::string name = req.matches[1];
  std::string type = "application/octet-stream";
  auto ends = [&](const char* s) { const std::string e(s); return name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0; };
  if (ends(".js")) type = "text/javascript; charset=utf-8";
  else if (ends(".css")) type = "text/css; charset=utf-8";
  else if (ends(".html")) type = "text/html; charset=utf-8";
  else if (ends(".svg")) type = "image/svg+xml";
  if (!serve_file(opt_.web_dir, name, type, req, res))
    write_problem(res, 404, kProblems + "not-found", "Not Found", "no web asset " + name);
}

}  // namespace colony::server
