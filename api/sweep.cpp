#include "api/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numeric>
#include <set>
#include <sstream>

#include "api/job.hpp"
#include "api/json_input.hpp"
#include "engine/scenes/measurements.hpp"
#include "results/h5file.hpp"

namespace colony::api {

using nlohmann::json;

namespace {

constexpr int kMaxAxes = 6;
constexpr int kMaxSeeds = 1000;

std::string at(const std::string& base, std::size_t i) { return base + "[" + std::to_string(i) + "]"; }

const FieldDef* find_field(const std::string& path) {
  for (const FieldDef& f : field_definitions())
    if (f.path() == path) return &f;
  return nullptr;
}

void check_keys(const json& obj, const std::string& where, std::initializer_list<const char*> allowed) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return it.key() == a; })) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw SpecError(where.empty() ? it.key() : where + "." + it.key(), "unknown field (allowed: " + list + ")");
    }
  }
}

bool whole(const json& v, std::int64_t lo, std::int64_t hi) {
  if (!v.is_number()) return false;
  const double x = v.get<double>();
  return std::isfinite(x) && x == std::floor(x) && x >= static_cast<double>(lo) && x <= static_cast<double>(hi);
}

double finite_number(const json& v, const std::string& path) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw SpecError(path, "must be a finite number");
  return v.get<double>();
}

SweepAxis parse_axis(const json& a, std::size_t k, int max_values) {
  const std::string p = at("axes", k);
  if (!a.is_object()) throw SpecError(p, "must be an object {\"field\": ..., \"values\": [...]} or {\"field\": ..., \"range\": {...}}");
  check_keys(a, p, {"field", "values", "range"});
  if (!a.contains("field") || !a["field"].is_string()) throw SpecError(p + ".field", "must be a run spec field path such as \"params.E\"");
  SweepAxis axis;
  axis.field = a["field"].get<std::string>();
  if (axis.field == "seed") throw SpecError(p + ".field", "seeds are varied by \"seeds\" and \"first_seed\", not by an axis");
  if (axis.field == "scene") throw SpecError(p + ".field", "a sweep runs one scene (the base spec's); sweep each scene apart");
  const FieldDef* def = find_field(axis.field);
  if (!def) throw SpecError(p + ".field", "\"" + axis.field + "\" is not a run spec field (docs/SPEC.md lists them)");
  if (a.contains("values") == a.contains("range")) throw SpecError(p, "give either \"values\" or \"range\", not both or neither");
  if (a.contains("values")) {
    const json& v = a["values"];
    if (!v.is_array() || v.empty()) throw SpecError(p + ".values", "must be a non-empty array");
    if (static_cast<int>(v.size()) > max_values)
      throw SpecError(p + ".values", "has " + std::to_string(v.size()) + " values; a sweep makes at most " +
                                         std::to_string(max_values) + " runs");
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v[i].is_object() || v[i].is_array()) throw SpecError(at(p + ".values", i), "must be a number, string, boolean or null");
      axis.values.push_back(v[i]);
    }
  } else {
    const json& r = a["range"];
    const std::string rp = p + ".range";
    if (!r.is_object()) throw SpecError(rp, "must be an object {\"from\", \"to\", \"count\", \"spacing\"}");
    check_keys(r, rp, {"from", "to", "count", "spacing"});
    for (const char* need : {"from", "to", "count"})
      if (!r.contains(need)) throw SpecError(rp + "." + need, "is required");
    if (def->type != FieldType::Number && def->type != FieldType::Integer)
      throw SpecError(rp, axis.field + " is not a number: list its values instead");
    const double from = finite_number(r["from"], rp + ".from"), to = finite_number(r["to"], rp + ".to");
    if (!whole(r["count"], 2, max_values))
      throw SpecError(rp + ".count", "must be an integer from 2 to " + std::to_string(max_values));
    const int count = r["count"].get<int>();
    if (r.contains("spacing") && !r["spacing"].is_string()) throw SpecError(rp + ".spacing", "must be \"linear\" or \"log\"");
    const std::string spacing = r.value("spacing", std::string("linear"));
    if (spacing != "linear" && spacing != "log") throw SpecError(rp + ".spacing", "must be \"linear\" or \"log\", not \"" + spacing + "\"");
    if (spacing == "log" && !(from > 0 && to > 0)) throw SpecError(rp, "log spacing needs from > 0 and to > 0");
    if (from == to) throw SpecError(rp + ".to", "must differ from \"from\"");
    for (int i = 0; i < count; ++i) {
      const double s = static_cast<double>(i) / (count - 1);
      double x = spacing == "log" ? std::exp(std::log(from) + s * (std::log(to) - std::log(from))) : from + s * (to - from);
      // 12 significant digits: a log range from 1e6 to 1.6e7 gives 4e6, not 3999999.9999999986.
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.12g", x);
      x = std::strtod(buf, nullptr);
      if (i == 0) x = from;
      if (i == count - 1) x = to;  // the ends exactly as written
      if (def->type == FieldType::Integer) {
        const json xi = static_cast<std::int64_t>(std::llround(x));
        if (!axis.values.empty() && axis.values.back() == xi)
          throw SpecError(rp + ".count", axis.field + " is an integer and the range gives " + xi.dump() + " twice: fewer values");
        axis.values.push_back(xi);
      } else {
        axis.values.push_back(x);
      }
    }
  }
  return axis;
}

void set_path(json& spec, const std::string& path, const json& value) {
  const auto dot = path.find('.');
  if (dot == std::string::npos) {
    spec[path] = value;
    return;
  }
  json& section = spec[path.substr(0, dot)];
  if (!section.is_object()) section = json::object();
  section[path.substr(dot + 1)] = value;
}

std::string describe(const json& axes, std::int64_t seed) {
  std::string s;
  for (auto it = axes.begin(); it != axes.end(); ++it) s += it.key() + " = " + it.value().dump() + ", ";
  return s + "seed " + std::to_string(seed);
}

}  // namespace

const std::vector<std::string>& sweep_observable_names() {
  static const std::vector<std::string> names = {"front_speed", "roughness", "final_cells", "final_time", "wall_seconds"};
  return names;
}

Sweep resolve_sweep(const json& given, const RunLimits& limits, const SweepLimits& sl) {
  if (!given.is_object()) throw SpecError("", "a sweep spec must be a JSON object {\"base\": {...}, \"axes\": [...], \"seeds\": N}");
  check_keys(given, "", {"base", "axes", "combine", "seeds", "first_seed", "observables", "window"});
  Sweep s;
  s.given = given;
  if (!given.contains("base")) throw SpecError("base", "is required: the run spec every run starts from");
  const json& base = given["base"];
  if (!base.is_object()) throw SpecError("base", "must be a run spec (an object)");
  if (!base.contains("scene") || !base["scene"].is_string()) throw SpecError("base.scene", "is required (a sweep runs one scene)");
  s.scene = base["scene"].get<std::string>();
  // The base on its own must be a valid spec: its errors are named base.*, not children[0].*.
  try {
    resolve_spec(base, std::nullopt, limits);
  } catch (const SpecError& e) {
    throw SpecError("base" + (e.path().empty() ? "" : "." + e.path()), e.reason(), e.rule());
  }

  const int max = std::max(1, sl.max_children);
  if (given.contains("axes")) {
    const json& axes = given["axes"];
    if (!axes.is_array()) throw SpecError("axes", "must be an array of axes");
    if (static_cast<int>(axes.size()) > kMaxAxes) throw SpecError("axes", "at most " + std::to_string(kMaxAxes) + " axes");
    std::set<std::string> seen;
    for (std::size_t k = 0; k < axes.size(); ++k) {
      s.axes.push_back(parse_axis(axes[k], k, max));
      if (!seen.insert(s.axes.back().field).second)
        throw SpecError(at("axes", k) + ".field", s.axes.back().field + " is already an axis");
    }
  }
  if (given.contains("combine") && !given["combine"].is_string()) throw SpecError("combine", "must be \"grid\" or \"zip\"");
  const std::string combine = given.value("combine", std::string("grid"));
  if (combine != "grid" && combine != "zip") throw SpecError("combine", "must be \"grid\" or \"zip\", not \"" + combine + "\"");
  s.zip = combine == "zip";
  if (s.zip)
    for (std::size_t k = 1; k < s.axes.size(); ++k)
      if (s.axes[k].values.size() != s.axes[0].values.size())
        throw SpecError(at("axes", k), "zip pairs the axes' values one by one: " + std::to_string(s.axes[k].values.size()) +
                                           " values here, " + std::to_string(s.axes[0].values.size()) + " in axes[0]");
  if (given.contains("seeds") && !whole(given["seeds"], 1, kMaxSeeds))
    throw SpecError("seeds", "must be an integer from 1 to " + std::to_string(kMaxSeeds) + " (runs per point)");
  s.seeds = given.value("seeds", 1);
  if (given.contains("first_seed")) {
    if (!whole(given["first_seed"], 0, 9007199254740991LL - kMaxSeeds)) throw SpecError("first_seed", "must be an integer >= 0");
    s.first_seed = given["first_seed"].get<std::int64_t>();
  } else if (base.contains("seed")) {
    // The base is a valid spec (checked above), so its seed is an integer in range; the seeds
    // after it must be too.
    if (!whole(base["seed"], 0, 9007199254740991LL - kMaxSeeds))
      throw SpecError("base.seed", "leaves no room for the sweep's seeds after it (at most 2^53 - 1 - 1000); give first_seed");
    s.first_seed = base["seed"].get<std::int64_t>();
  }
  if (given.contains("observables")) {
    const json& o = given["observables"];
    if (!o.is_array() || o.empty()) throw SpecError("observables", "must be a non-empty array of observable names");
    for (std::size_t i = 0; i < o.size(); ++i) {
      const auto& names = sweep_observable_names();
      if (!o[i].is_string() || std::find(names.begin(), names.end(), o[i].get<std::string>()) == names.end()) {
        std::string list;
        for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
        throw SpecError(at("observables", i), "must be one of " + list);
      }
      if (std::find(s.observables.begin(), s.observables.end(), o[i].get<std::string>()) != s.observables.end())
        throw SpecError(at("observables", i), "is listed twice");
      s.observables.push_back(o[i].get<std::string>());
    }
  } else {
    s.observables = sweep_observable_names();
  }
  if (given.contains("window")) {
    const json& w = given["window"];
    if (!w.is_object()) throw SpecError("window", "must be an object {\"from\": 0.5, \"to\": 1} (fractions of each run's time)");
    check_keys(w, "window", {"from", "to"});
    if (w.contains("from")) s.window_from = finite_number(w["from"], "window.from");
    if (w.contains("to")) s.window_to = finite_number(w["to"], "window.to");
    if (!(s.window_from >= 0 && s.window_from < 1)) throw SpecError("window.from", "must be in [0, 1)");
    if (!(s.window_to > s.window_from && s.window_to <= 1)) throw SpecError("window.to", "must be in (window.from, 1]");
  }

  // Points: the grid (first axis slowest) or the zipped values.
  std::int64_t points = 1;
  if (s.zip) points = s.axes.empty() ? 1 : static_cast<std::int64_t>(s.axes[0].values.size());
  else
    for (const auto& a : s.axes) points = std::min<std::int64_t>(points * static_cast<std::int64_t>(a.values.size()), 1LL << 40);
  const std::int64_t runs = points * s.seeds;
  if (runs > max)
    throw SpecError(s.axes.empty() ? "seeds" : "axes",
                    "the sweep would make " + std::to_string(runs) + " runs (" + std::to_string(points) + " points x " +
                        std::to_string(s.seeds) + " seeds); the limit is " + std::to_string(max),
                    "sweep-size");
  s.points = static_cast<int>(points);

  for (int p = 0; p < s.points; ++p) {
    json axes_at = json::object();
    json child = base;
    int rest = p;
    for (int k = static_cast<int>(s.axes.size()) - 1; k >= 0; --k) {
      const auto& a = s.axes[static_cast<std::size_t>(k)];
      const std::size_t i = s.zip ? static_cast<std::size_t>(p) : static_cast<std::size_t>(rest) % a.values.size();
      if (!s.zip) rest /= static_cast<int>(a.values.size());
      axes_at[a.field] = a.values[i];
      set_path(child, a.field, a.values[i]);
    }
    for (int k = 0; k < s.seeds; ++k) {
      SweepChild c;
      c.index = p * s.seeds + k;
      c.point = p;
      c.axes = axes_at;
      c.seed = s.first_seed + k;
      json spec = child;
      spec["seed"] = c.seed;
      try {
        c.spec = resolve_spec(spec, s.scene, limits);
      } catch (const SpecError& e) {
        throw SpecError(at("children", static_cast<std::size_t>(c.index)) + (e.path().empty() ? "" : "." + e.path()),
                        e.reason() + " (run " + std::to_string(c.index) + ": " + describe(c.axes, c.seed) + ")", e.rule());
      }
      s.children.push_back(std::move(c));
    }
  }

  json axes = json::array();
  for (const auto& a : s.axes) axes.push_back({{"field", a.field}, {"values", a.values}});
  s.resolved = {{"base", base},
                {"scene", s.scene},
                {"axes", axes},
                {"combine", combine},
                {"seeds", s.seeds},
                {"first_seed", s.first_seed},
                {"observables", s.observables},
                {"window", {{"from", s.window_from}, {"to", s.window_to}}},
                {"points", s.points},
                {"runs", static_cast<int>(s.children.size())}};
  return s;
}

Sweep resolve_sweep_text(const std::string& text, const RunLimits& limits, const SweepLimits& sl) {
  return resolve_sweep(parse_json(text), limits, sl);
}

json sweep_schema() {
  json axis = {
      {"type", "object"},
      {"required", {"field"}},
      {"additionalProperties", false},
      {"properties",
       {{"field", {{"type", "string"}, {"description", "A run spec field path, e.g. params.E (not seed or scene)"}}},
        {"values", {{"type", "array"}, {"minItems", 1}, {"description", "numbers, strings or booleans: the field's values"}}},
        {"range",
         {{"type", "object"},
          {"required", {"from", "to", "count"}},
          {"additionalProperties", false},
          {"properties",
           {{"from", {{"type", "number"}}},
            {"to", {{"type", "number"}}},
            {"count", {{"type", "integer"}, {"minimum", 2}}},
            {"spacing", {{"enum", {"linear", "log"}}, {"default", "linear"}}}}}}}}}};
  return {{"$schema", "https://json-schema.org/draft/2020-12/schema"},
          {"title", "colony sweep spec"},
          {"type", "object"},
          {"required", {"base"}},
          {"additionalProperties", false},
          {"properties",
           {{"base", {{"type", "object"}, {"description", "The run spec every run of the sweep starts from (its scene is the sweep's)"}}},
            {"axes", {{"type", "array"}, {"maxItems", kMaxAxes}, {"items", axis}}},
            {"combine", {{"enum", {"grid", "zip"}}, {"default", "grid"}}},
            {"seeds", {{"type", "integer"}, {"minimum", 1}, {"maximum", kMaxSeeds}, {"default", 1}}},
            {"first_seed", {{"type", "integer"}, {"minimum", 0}}},
            {"observables", {{"type", "array"}, {"minItems", 1}, {"uniqueItems", true}, {"items", {{"enum", sweep_observable_names()}}}}},
            {"window",
             {{"type", "object"},
              {"additionalProperties", false},
              {"properties", {{"from", {{"type", "number"}, {"minimum", 0}, {"exclusiveMaximum", 1}, {"default", 0.5}}},
                              {"to", {{"type", "number"}, {"exclusiveMinimum", 0}, {"maximum", 1}, {"default", 1}}}}}}}}}};
}

json sweep_process_summary() {
  return {{"id", "sweep"},
          {"title", "Sweep: one run spec varied along axes and over seeds"},
          {"description", "Runs a base run spec for every combination of axis values (grid) or for the axes' values "
                          "side by side (zip), each with several seeds, as ordinary jobs linked to this one; "
                          "summarises front speed, roughness, final cells and wall time per run and over seeds "
                          "(results: summary.csv, summary.json, aggregate.csv)."},
          {"version", "1.0.0"},
          {"jobControlOptions", {"async-execute", "dismiss"}},
          {"outputTransmission", {"reference"}},
          {"links", json::array({{{"href", "/processes/sweep"}, {"rel", "self"}, {"type", "application/json"}},
                                 {{"href", "/processes/sweep/execution"},
                                  {"rel", "http://www.opengis.net/def/rel/ogc/1.0/execute"},
                                  {"type", "application/json"}}})}};
}

json sweep_process_description() {
  json d = sweep_process_summary();
  const json schema = sweep_schema();
  json inputs = json::object();
  for (const auto& [name, sub] : schema.at("properties").items()) {
    json in = {{"title", name}, {"schema", openapi30_schema(sub)}, {"minOccurs", name == "base" ? 1 : 0}, {"maxOccurs", 1}};
    if (sub.contains("description")) in["description"] = sub["description"];
    inputs[name] = in;
  }
  d["inputs"] = inputs;
  json outputs = json::object();
  for (const auto& n : sweep_result_names())
    outputs[n] = {{"title", n},
                  {"schema", {{"type", "string"}, {"contentMediaType", n.size() > 4 && n.substr(n.size() - 4) == ".csv" ? "text/csv" : "application/json"}}}};
  d["outputs"] = outputs;
  d["x-sweep-spec-schema"] = schema;
  return d;
}

Sweep resolve_sweep_request(const json& body, const RunLimits& limits, const SweepLimits& sl) {
  if (body.is_object() && body.contains("inputs")) {
    for (const auto& [k, v] : body.items())
      if (k != "inputs" && k != "outputs" && k != "response" && k != "subscriber" && k != "mode")
        throw SpecError(k, "unknown member of an execute request (expected inputs, outputs, response, mode, subscriber)");
    if (body.contains("mode") && !(body["mode"] == "async" || body["mode"] == "auto"))
      throw SpecError("mode", "must be \"async\" or \"auto\": this server runs every job asynchronously");
    try {
      return resolve_sweep(body["inputs"], limits, sl);
    } catch (const SpecError& e) {
      throw SpecError(e.path().empty() ? "inputs" : "inputs." + e.path(), e.reason(), e.rule());
    }
  }
  return resolve_sweep(body, limits, sl);
}

const std::vector<std::string>& sweep_result_names() {
  static const std::vector<std::string> names = {"summary.json", "summary.csv", "aggregate.csv"};
  return names;
}

// ---- the summary --------------------------------------------------------------------------------

namespace {

struct Window {
  std::vector<double> t, y;
};

Window window_of(const results::H5File& f, const std::string& name, double a, double b, double T) {
  Window w;
  const auto t = f.series_time(name), y = f.series(name);
  for (std::size_t i = 0; i < std::min(t.size(), y.size()); ++i)
    if (t[i] >= a * T - 1e-12 * T && t[i] <= b * T + 1e-12 * T) {
      w.t.push_back(t[i]);
      w.y.push_back(y[i]);
    }
  return w;
}

json window_json(double a, double b, double T) { return {a * T, b * T}; }

}  // namespace

json run_observables(const std::string& file, const std::vector<std::string>& names, double a, double b) {
  const results::H5File f(file);
  const auto t = f.series_time("front_position");
  const double T = t.empty() ? 0.0 : t.back();
  json out = json::object();
  for (const std::string& n : names) {
    if (n == "front_speed") {
      const Window w = window_of(f, "front_position", a, b, T);
      if (w.t.size() < 3) {
        out[n] = {{"value", nullptr}, {"reason", "fewer than 3 samples in the window"}};
        continue;
      }
      const LinearFit fit = fit_line(w.t, w.y);
      out[n] = {{"value", fit.slope}, {"error", fit.slope_error}, {"unit", "um/h"},
                {"method", "least-squares slope of front_position"}, {"window", window_json(a, b, T)}, {"samples", w.t.size()}};
    } else if (n == "roughness") {
      const Window w = window_of(f, "roughness", a, b, T);
      if (w.y.empty()) {
        out[n] = {{"value", nullptr}, {"reason", "no samples in the window"}};
        continue;
      }
      const MeanError me = block_mean(w.y);
      out[n] = {{"value", me.mean}, {"error", me.error}, {"unit", "um^2"}, {"method", "mean, standard error of 4 block means"},
                {"window", window_json(a, b, T)}, {"samples", w.y.size()}};
    } else if (n == "final_cells") {
      const auto c = f.series("cells");
      out[n] = {{"value", c.empty() ? json(nullptr) : json(static_cast<std::int64_t>(c.back()))}};
    } else if (n == "final_time") {
      out[n] = {{"value", T}, {"unit", "h"}};
    } else if (n == "wall_seconds") {
      // All attempts of a resumed run together.
      const char* ds = f.has("/timing/total_wall_seconds") ? "/timing/total_wall_seconds" : "/timing/wall_seconds";
      const auto v = f.has(ds) ? f.doubles(ds) : std::vector<double>{};
      out[n] = {{"value", v.empty() ? json(nullptr) : json(v[0])}, {"unit", "s"}};
    }
  }
  return out;
}

json sweep_summary(const Sweep& s, const std::vector<ChildState>& states) {
  json runs = json::array();
  for (const SweepChild& c : s.children) {
    const ChildState st = c.index < static_cast<int>(states.size()) ? states[static_cast<std::size_t>(c.index)] : ChildState{};
    json r = {{"index", c.index}, {"point", c.point}, {"axes", c.axes}, {"seed", c.seed},
              {"status", st.status.empty() ? "accepted" : st.status}};
    if (!st.job.empty()) r["job"] = st.job;
    json obs = json::object();
    for (const auto& n : s.observables) obs[n] = nullptr;
    const bool finished = st.status != "accepted" && st.status != "running" && !st.status.empty();
    if (finished && !st.result_file.empty() && std::filesystem::exists(st.result_file)) {
      try {
        obs = run_observables(st.result_file, s.observables, s.window_from, s.window_to);
        r["result_status"] = results::H5File(st.result_file).string_attr("/", "status");
      } catch (const std::exception& e) {
        r["error"] = std::string("cannot read the result: ") + e.what();
      }
    }
    r["observables"] = obs;
    runs.push_back(std::move(r));
  }
  // Over the seeds of each point whose run succeeded: the spread between seeds is the error.
  json points = json::array();
  for (int p = 0; p < s.points; ++p) {
    json pt = {{"point", p}, {"axes", s.children.empty() ? json::object() : s.children[static_cast<std::size_t>(p * s.seeds)].axes}};
    int ok = 0;
    json obs = json::object();
    for (const auto& n : s.observables) {
      std::vector<double> v;
      for (int k = 0; k < s.seeds; ++k) {
        const json& r = runs[static_cast<std::size_t>(p * s.seeds + k)];
        if (r["status"] != "successful") continue;
        const json& o = r["observables"][n];
        if (o.is_object() && o["value"].is_number()) v.push_back(o["value"].get<double>());
      }
      json a = {{"n", v.size()}, {"mean", nullptr}, {"se", nullptr}};
      if (!v.empty()) {
        const double m = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
        a["mean"] = m;
        if (v.size() > 1) {
          double s2 = 0;
          for (double x : v) s2 += (x - m) * (x - m);
          a["sd"] = std::sqrt(s2 / static_cast<double>(v.size() - 1));
          a["se"] = std::sqrt(s2 / static_cast<double>(v.size() - 1) / static_cast<double>(v.size()));
        }
      }
      obs[n] = a;
    }
    for (int k = 0; k < s.seeds; ++k)
      if (runs[static_cast<std::size_t>(p * s.seeds + k)]["status"] == "successful") ++ok;
    pt["successful"] = ok;
    pt["observables"] = obs;
    points.push_back(std::move(pt));
  }
  json counts = json::object();
  for (const json& r : runs) counts[r["status"].get<std::string>()] = counts.value(r["status"].get<std::string>(), 0) + 1;
  json sweep = s.resolved;
  sweep.erase("base");
  return {{"sweep", sweep},
          {"counts", counts},
          {"aggregation", "over the seeds of each point whose run succeeded: mean, sample standard deviation (sd) and "
                          "standard error of the mean (se = sd / sqrt(n))"},
          {"runs", runs},
          {"points", points}};
}

namespace {

std::string csv_field(const json& v) {
  if (v.is_null()) return "";
  if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
  if (v.is_number()) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.10g", v.get<double>());
    return buf;
  }
  const std::string s = v.is_string() ? v.get<std::string>() : v.dump();
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::vector<std::string> axis_fields(const json& summary) {
  std::vector<std::string> f;
  for (const json& a : summary["sweep"]["axes"]) f.push_back(a["field"].get<std::string>());
  return f;
}

bool has_error(const std::string& n) { return n == "front_speed" || n == "roughness"; }

}  // namespace

std::string summary_csv(const json& summary) {
  std::ostringstream o;
  const auto fields = axis_fields(summary);
  const auto names = summary["sweep"]["observables"].get<std::vector<std::string>>();
  o << "index";
  for (const auto& f : fields) o << "," << csv_field(f);
  o << ",seed,status";
  for (const auto& n : names) o << "," << n << (has_error(n) ? "," + n + "_error" : "");
  o << ",job\r\n";
  for (const json& r : summary["runs"]) {
    o << r["index"].dump();
    for (const auto& f : fields) o << "," << csv_field(r["axes"][f]);
    o << "," << r["seed"].dump() << "," << csv_field(r["status"]);
    for (const auto& n : names) {
      const json& v = r["observables"][n];
      o << "," << (v.is_object() ? csv_field(v["value"]) : "");
      if (has_error(n)) o << "," << (v.is_object() && v.contains("error") ? csv_field(v["error"]) : "");
    }
    o << "," << csv_field(r.value("job", json()));
    o << "\r\n";
  }
  return o.str();
}

std::string aggregate_csv(const json& summary) {
  std::ostringstream o;
  const auto fields = axis_fields(summary);
  const auto names = summary["sweep"]["observables"].get<std::vector<std::string>>();
  o << "point";
  for (const auto& f : fields) o << "," << csv_field(f);
  o << ",successful";
  for (const auto& n : names) o << "," << n << "_mean," << n << "_se," << n << "_n";
  o << "\r\n";
  for (const json& p : summary["points"]) {
    o << p["point"].dump();
    for (const auto& f : fields) o << "," << csv_field(p["axes"][f]);
    o << "," << p["successful"].dump();
    for (const auto& n : names) {
      const json& a = p["observables"][n];
      o << "," << csv_field(a["mean"]) << "," << csv_field(a["se"]) << "," << a["n"].dump();
    }
    o << "\r\n";
  }
  return o.str();
}

}  // namespace colony::api
