// The OpenAPI 3.0 document, built from the route table (server/http_api.cpp) so that it lists
// exactly the routes the server has.
#include "api/job.hpp"
#include "api/run_spec.hpp"
#include "server/http_api.hpp"

namespace colony::server {

using nlohmann::json;

namespace {

json ref(const std::string& name) { return {{"$ref", "#/components/schemas/" + name}}; }

json components() {
  json link = {{"type", "object"},
               {"required", {"href"}},
               {"properties", {{"href", {{"type", "string"}}}, {"rel", {{"type", "string"}}},
                               {"type", {{"type", "string"}}}, {"title", {{"type", "string"}}}}}};
  json status_info = {
      {"type", "object"},
      {"required", {"jobID", "status", "type"}},
      {"properties",
       {{"jobID", {{"type", "string"}, {"pattern", "^[0-9a-f]{32}$"}}},
        {"processID", {{"type", "string"}}},
        {"type", {{"type", "string"}, {"enum", {"process"}}}},
        {"status", {{"type", "string"}, {"enum", {"accepted", "running", "successful", "failed", "dismissed"}}}},
        {"message", {{"type", "string"}}},
        {"created", {{"type", "string"}, {"format", "date-time"}}},
        {"started", {{"type", "string"}, {"format", "date-time"}}},
        {"finished", {{"type", "string"}, {"format", "date-time"}}},
        {"updated", {{"type", "string"}, {"format", "date-time"}}},
        {"progress", {{"type", "integer"}, {"minimum", 0}, {"maximum", 100}}},
        {"attempts", {{"type", "integer"}, {"description", "times a worker started it (a restart re-runs an interrupted job)"}}},
        {"progress_detail",
         {{"type", "object"},
          {"description", "fraction of the nearest stop condition, step, cells, time (h), wall_seconds, eta_seconds, cell_steps"}}},
        {"metrics",
         {{"type", "object"},
          {"description", "the latest metrics sample: time (h), cells, front_position (um), roughness (um^2), width (um), "
                          "speed (um/h), max_overlap (h/d), dt (h), biomass, nutrient_consumed, ..."}}},
        {"links", {{"type", "array"}, {"items", ref("link")}}}}}};
  json exception = {{"type", "object"},
                    {"required", {"type"}},
                    {"description", "RFC 7807 problem details (the OGC exception schema)"},
                    {"properties", {{"type", {{"type", "string"}}}, {"title", {{"type", "string"}}},
                                    {"status", {{"type", "integer"}}}, {"detail", {{"type", "string"}}},
                                    {"field", {{"type", "string"}, {"description", "JSON path of the offending field"}}},
                                    {"reason", {{"type", "string"}}}}}};
  return {{"schemas",
           {{"link", link},
            {"statusInfo", status_info},
            {"exception", exception},
            {"jobList", {{"type", "object"}, {"required", {"jobs", "links"}},
                         {"properties", {{"jobs", {{"type", "array"}, {"items", ref("statusInfo")}}},
                                         {"links", {{"type", "array"}, {"items", ref("link")}}}}}}},
            {"processList", {{"type", "object"}, {"required", {"processes", "links"}},
                             {"properties", {{"processes", {{"type", "array"}, {"items", {{"type", "object"}}}}},
                                             {"links", {{"type", "array"}, {"items", ref("link")}}}}}}},
            {"runSpec", api::openapi30_schema(api::json_schema())},
            {"execute", {{"type", "object"},
                         {"description", "OGC execute request; the bare run spec is accepted too"},
                         {"properties", {{"inputs", ref("runSpec")},
                                         {"response", {{"type", "string"}, {"enum", {"document", "raw"}}}}}}}}}},
          {"securitySchemes", {{"bearer", {{"type", "http"}, {"scheme", "bearer"},
                                           {"description", "only when colonyd runs with --token; ?access_token= works too"}}}}}};
}

json response_for(const Route& r, int code) {
  auto problem = [](const std::string& d) {
    return json{{"description", d}, {"content", {{"application/problem+json", {{"schema", ref("exception")}}}}}};
  };
  auto body = [](const std::string& d, const std::string& type, const json& schema) {
    return json{{"description", d}, {"content", {{type, {{"schema", schema}}}}}};
  };
  switch (code) {
    case 200:
      if (r.operation_id == "getStatus" || r.operation_id == "dismiss") return body("statusInfo", "application/json", ref("statusInfo"));
      if (r.operation_id == "getJobs") return body("job list", "application/json", ref("jobList"));
      if (r.operation_id == "getProcesses") return body("process list", "application/json", ref("processList"));
      if (r.operation_id == "getResult") return body("the file", "application/x-hdf5", {{"type", "string"}, {"format", "binary"}});
      if (r.operation_id == "getJobEvents")
        return body("event stream: `event: status|progress|metrics`, `data:` JSON; metrics carry `id:` (their sample number, for Last-Event-ID)",
                    "text/event-stream", {{"type", "string"}});
      if (r.operation_id == "getMetrics") return body("Prometheus text format 0.0.4", "text/plain", {{"type", "string"}});
      if (r.operation_id == "getWebAsset") return body("file", "application/octet-stream", {{"type", "string"}});
      if (r.operation_id == "getAPIDefinition") return body("OpenAPI 3.0", "application/vnd.oai.openapi+json;version=3.0", {{"type", "object"}});
      if (r.operation_id == "getLandingPage")
        return {{"description", "links (JSON) or the jobs page (text/html, for Accept: text/html)"},
                {"content", {{"application/json", {{"schema", {{"type", "object"}}}}}, {"text/html", {{"schema", {{"type", "string"}}}}}}}};
      return body("OK", "application/json", {{"type", "object"}});
    case 201: return {{"description", "job accepted; Location: /jobs/{jobID}"},
                      {"headers", {{"Location", {{"schema", {{"type", "string"}}}}}}},
                      {"content", {{"application/json", {{"schema", ref("statusInfo")}}}}}};
    case 206: return body("partial content (Range)", "application/x-hdf5", {{"type", "string"}, {"format", "binary"}});
    case 400: return problem("malformed JSON, a bad field (named in `field`) or a bad query parameter");
    case 404: return problem("no such process, job or result; `result-not-ready` while the job runs");
    case 411: return problem("a body without Content-Length (Transfer-Encoding is not accepted)");
    case 413: return problem("body over --max-body-bytes");
    case 415: return problem("body is not application/json");
    case 416: return problem("range not satisfiable");
    case 429: return problem("queue full (--max-queued); Retry-After");
    case 500: return problem("the job failed: an exception saying why (type job-failed), with a link to a partial result file if one was kept");
    case 503: return problem("draining, too many event streams, or the job store does not answer");
    case 507: return problem("the job store's disk is full: nothing was accepted");
    default: return problem("error");
  }
}

}  // namespace

json Service::openapi() const {
  json paths = json::object();
  for (const Route& r : routes_) {
    json op = {{"operationId", r.operation_id}, {"summary", r.summary}, {"responses", json::object()}};
    json params = json::array();
    for (const auto& name : path_parameters(r.path))
      params.push_back({{"name", name}, {"in", "path"}, {"required", true}, {"schema", {{"type", "string"}}}});
    if (r.operation_id == "getJobs") {
      auto list_param = [&](const char* name, const char* desc, json items) {
        params.push_back({{"name", name}, {"in", "query"}, {"description", desc}, {"style", "form"}, {"explode", false},
                          {"schema", {{"type", "array"}, {"items", items}}}});
      };
      list_param("type", "job types: process (the only one)", {{"type", "string"}, {"enum", {"process"}}});
      list_param("processID", "jobs of these processes", {{"type", "string"}});
      list_param("status", "jobs in these states", {{"type", "string"}, {"enum", {"accepted", "running", "successful", "failed", "dismissed"}}});
      params.push_back({{"name", "datetime"}, {"in", "query"},
                        {"description", "jobs created at this RFC 3339 date-time or within this interval (start/end, either may be .. or empty)"},
                        {"schema", {{"type", "string"}}}});
      for (const char* d : {"minDuration", "maxDuration"})
        params.push_back({{"name", d}, {"in", "query"},
                          {"description", "seconds from started to finished (or to now while running); jobs not started are left out"},
                          {"schema", {{"type", "integer"}, {"minimum", 0}}}});
      params.push_back({{"name", "limit"}, {"in", "query"}, {"schema", {{"type", "integer"}, {"minimum", 1}, {"maximum", 10000}, {"default", 10}}}});
      params.push_back({{"name", "before"}, {"in", "query"}, {"description", "paging: jobs submitted before this sequence number (links rel=next)"},
                        {"schema", {{"type", "integer"}, {"minimum", 1}}}});
      params.push_back({{"name", "after"}, {"in", "query"}, {"description", "paging: jobs submitted after this sequence number (links rel=prev)"},
                        {"schema", {{"type", "integer"}, {"minimum", 1}}}});
    }
    if (r.operation_id == "getProcesses") {
      params.push_back({{"name", "limit"}, {"in", "query"}, {"schema", {{"type", "integer"}, {"minimum", 1}, {"maximum", 10000}, {"default", 10}}}});
      params.push_back({{"name", "offset"}, {"in", "query"}, {"description", "paging (links rel=next, prev)"},
                        {"schema", {{"type", "integer"}, {"minimum", 0}}}});
    }
    if (r.operation_id == "execute")
      params.push_back({{"name", "Prefer"}, {"in", "header"},
                        {"description", "respond-async is honoured (Preference-Applied): every job runs asynchronously"},
                        {"schema", {{"type", "string"}}}});
    if (r.operation_id == "getJobEvents")
      params.push_back({{"name", "Last-Event-ID"}, {"in", "header"}, {"description", "resume after this metrics sample"},
                        {"schema", {{"type", "integer"}}}});
    if (r.operation_id == "getResult")
      params.push_back({{"name", "Range"}, {"in", "header"}, {"schema", {{"type", "string"}}}});
    if (!params.empty()) op["parameters"] = params;
    if (r.method == "POST")
      op["requestBody"] = {{"required", true}, {"content", {{"application/json", {{"schema", ref("execute")}}}}}};
    for (int code : r.responses) op["responses"][std::to_string(code)] = response_for(r, code);
    if (r.path != "/health") op["responses"]["401"] = {{"description", "token missing or wrong (only with --token)"},
                                                       {"content", {{"application/problem+json", {{"schema", ref("exception")}}}}}};
    std::string method = r.method;
    for (auto& ch : method) ch = static_cast<char>(std::tolower(ch));
    paths[r.path][method] = op;
  }
  return {{"openapi", "3.0.3"},
          {"info", {{"title", "colonyd"},
                    {"version", "0.1.0"},
                    {"description", "Colony growth simulations (Farrell, Hallatschek, Marenduzzo, Waclaw, PRL 2013) as "
                                    "OGC API - Processes 1.0 jobs (Core, JSON, Job list, Dismiss), with Server-Sent Events."}}},
          {"servers", json::array({{{"url", "/"}}})},
          {"security", json::array({json::object(), {{"bearer", json::array()}}})},
          {"paths", paths},
          {"components", components()}};
}

}  // namespace colony::server
