#include "api/job.hpp"
#include "api/sweep.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>

#include "api/runner.hpp"
#include "results/h5file.hpp"
#include "results/snapshot.hpp"

namespace colony::api {

using nlohmann::json;

namespace {

struct SceneText {
  const char* title;
  const char* description;
};

const std::map<std::string, SceneText>& scene_texts() {
  static const std::map<std::string, SceneText> t = {
      {"strip2d",
       {"Planar front in a periodic strip (2D agents)",
        "A line of cells at a hard wall grows into a strip periodic across params.width, fed by a "
        "nutrient that diffuses from a boundary kept numerics.nutrient_ahead ahead of the front. "
        "The front's speed, roughness and width are measured (Farrell et al., PRL 2013, Figs. 1-3)."}},
      {"radial2d",
       {"Radial colony from one cell (2D agents)",
        "One cell grows into a colony on a plane with a diffusing nutrient supplied from a circle "
        "kept ahead of the front; radius, roughness of R(theta) and front speed are measured."}},
      {"vertical2d",
       {"Colony in the vertical plane over agar (2D agents, adhesion)",
        "One cell on the agar surface grows into a colony in the xz plane: Hertz repulsion from the "
        "substrate, constant cell-cell and cell-substrate adhesion within params.adhesion_range, the "
        "nutrient diffusing in the agar (z < 0) only. Cells escape upwards; radius and speed are "
        "measured (Farrell et al., Fig. 4)."}},
      {"agents1d",
       {"Rods on a line (1D agents)",
        "The fully 1D agent model: rods pushing their neighbours with Hertz overlaps, growing on a 1D "
        "nutrient from a wall at x = 0 into fresh nutrient; implicit (tridiagonal Newton) or explicit "
        "mechanics. Front speed and the bulk density are measured (Farrell et al., Fig. 3)."}},
      {"continuum1d-incompressible",
       {"Incompressible continuum front (1D PDE)",
        "Eqs. (1)-(2) of the paper: an incompressible colony whose front x0 is pushed by growth "
        "everywhere behind it, a conservative implicit nutrient scheme, x0 tracked to sub-cell "
        "accuracy; stops cleanly at numerics.domain_length - domain_margin."}},
      {"continuum1d-compressible",
       {"Compressible continuum front (1D PDE)",
        "Eqs. (6)-(8): density transport by the pressure-friction velocity with p = E (1 - rho0/rho)^(3/2), "
        "finite volumes, backward Euler with Newton (stable for any G = E / (mu D rho0)); fields c, rho, "
        "v, p are written at every snapshot."}},
  };
  return t;
}

class Bridge : public RunObserver {
 public:
  explicit Bridge(JobReporter& r) : r_(r) {}
  void on_progress(const Progress& p) override {
    r_.progress({{"fraction", p.fraction}, {"step", p.step}, {"cells", p.cells}, {"time", p.time},
                 {"wall_seconds", p.wall_seconds}, {"eta_seconds", p.eta_seconds},
                 {"cell_steps", p.cell_steps}});
  }
  void on_snapshot(const std::string& file) override { r_.snapshot(file); }
  void on_metrics(const Metrics& m) override {
    r_.metrics({{"step", m.step}, {"time", m.time}, {"cells", m.cells}, {"frozen_cells", m.frozen_cells},
                {"biomass", m.biomass}, {"nutrient_consumed", m.nutrient_consumed},
                {"front_position", m.front_position}, {"roughness", m.roughness}, {"width", m.width},
                {"speed", m.speed}, {"max_overlap", m.max_overlap}, {"mean_overlap", m.mean_overlap},
                {"packing_fraction", m.packing_fraction}, {"active_layer_width", m.active_layer_width},
                {"dt", m.dt}});
  }
  bool cancel_requested() override { return r_.cancel_requested(); }
  bool suspend_requested() override { return r_.suspend_requested(); }
  void on_checkpoint(const Checkpoint& c) override { r_.checkpoint(checkpoint_json(c)); }
  void on_resumed(const Checkpoint& c, const std::string& file) override {
    // The samples the rebuilt file holds, in the form on_metrics reports them.
    std::vector<json> samples;
    try {
      results::H5File f(file);
      static const char* const ints[] = {"cells", "frozen_cells"};
      static const char* const reals[] = {"biomass", "nutrient_consumed", "front_position", "roughness", "width", "speed",
                                          "max_overlap", "mean_overlap", "packing_fraction", "active_layer_width", "dt"};
      const std::vector<double> step = f.doubles("/observables/cells/step"), time = f.doubles("/observables/cells/time");
      samples.assign(step.size(), json::object());
      for (std::size_t k = 0; k < step.size(); ++k) {
        samples[k]["step"] = static_cast<std::int64_t>(step[k]);
        samples[k]["time"] = time[k];
      }
      for (const char* n : ints) {
        const auto v = f.series(n);
        for (std::size_t k = 0; k < std::min(v.size(), samples.size()); ++k) samples[k][n] = static_cast<std::int64_t>(v[k]);
      }
      for (const char* n : reals) {
        const auto v = f.series(n);
        for (std::size_t k = 0; k < std::min(v.size(), samples.size()); ++k) samples[k][n] = v[k];
      }
    } catch (const std::exception& e) {
      r_.note(std::string("the resumed file's observables could not be read: ") + e.what());
    }
    int frames = 0;
    try {
      frames = results::ResultFile(file).frames();
    } catch (const std::exception&) {
    }
    r_.resumed(checkpoint_json(c), samples, file, frames);
  }

 private:
  static json checkpoint_json(const Checkpoint& c) {
    return {{"taken", utc_rfc3339(c.taken_at)}, {"step", c.step}, {"time", c.time}, {"attempt", c.attempt}};
  }
  JobReporter& r_;
};

JobOutcome outcome_json(const RunOutcome& o) {
  JobOutcome out;
  out.status = status_name(o.status);
  out.message = o.message;
  out.summary = {{"steps", o.steps}, {"cells", o.cells}, {"time", o.time}, {"wall_seconds", o.wall_seconds},
                 {"total_wall_seconds", o.total_wall_seconds}, {"attempt", o.attempt}};
  return out;
}

}  // namespace

JobOutcome run_job(const ResolvedSpec& spec, const std::string& output_path, JobReporter& reporter,
                   int threads) {
  // run_to_file's omp_set_num_threads sets the calling thread's own setting: each worker
  // thread keeps its own.
  Bridge bridge(reporter);
  FileRunOptions fo;
  fo.refuse_other_spec = false;  // the job's spec is the spec: another one's checkpoint is stale
  fo.note = [&](const std::string& n) { reporter.note(n); };
  return outcome_json(run_to_file(spec, output_path, &bridge, threads, fo));
}

JobOutcome continue_job(const std::string& parent_file, const std::string& parent_job, const ResolvedSpec& spec,
                        const std::string& output_path, JobReporter& reporter, int threads) {
  Bridge bridge(reporter);
  FileRunOptions fo;
  fo.refuse_other_spec = false;
  fo.note = [&](const std::string& n) { reporter.note(n); };
  return outcome_json(continue_to_file(parent_file, parent_job, spec, output_path, &bridge, threads, fo));
}

std::vector<std::string> process_ids() {
  std::vector<std::string> ids;
  for (const auto& s : scene_names())
    if (scene_runnable(s)) ids.push_back(s);
  ids.push_back("sweep");
  return ids;
}

json process_summary(const std::string& id) {
  if (id == "sweep") return sweep_process_summary();
  const auto& t = scene_texts().at(id);
  return {{"id", id},
          {"title", t.title},
          {"description", t.description},
          {"version", "1.0.0"},
          {"jobControlOptions", {"async-execute", "dismiss"}},
          {"outputTransmission", {"reference"}},
          {"links", json::array({{{"href", "/processes/" + id}, {"rel", "self"}, {"type", "application/json"}},
                                 {{"href", "/processes/" + id + "/execution"},
                                  {"rel", "http://www.opengis.net/def/rel/ogc/1.0/execute"},
                                  {"type", "application/json"}}})}};
}

json openapi30_schema(const json& s) {
  if (!s.is_object()) return s;
  json o = json::object();
  for (const auto& [k, v] : s.items()) {
    if (k.rfind("x-", 0) == 0 || k == "$schema" || k == "$id" || k == "allOf") continue;
    if (k == "type" && v.is_array()) {
      json types = json::array();
      for (const auto& t : v)
        if (t != "null") types.push_back(t);
      o["type"] = types.size() == 1 ? types[0] : types;
      if (types.size() != v.size()) o["nullable"] = true;
    } else if (k == "exclusiveMinimum" && v.is_number()) {
      o["minimum"] = v;
      o["exclusiveMinimum"] = true;
    } else if (k == "const") {
      o["enum"] = json::array({v});
    } else if (k == "properties") {
      o[k] = json::object();
      for (const auto& [name, sub] : v.items()) o[k][name] = openapi30_schema(sub);
    } else if (k == "items" || (k == "additionalProperties" && v.is_object())) {
      o[k] = openapi30_schema(v);
    } else {
      o[k] = v;
    }
  }
  return o;
}

json process_description(const std::string& id) {
  if (id == "sweep") return sweep_process_description();
  if (!scene_texts().count(id) || !scene_runnable(id)) throw std::out_of_range("unknown process " + id);
  json d = process_summary(id);
  const json schema = json_schema(id);
  json inputs = json::object();
  for (const auto& [name, sub] : schema.at("properties").items()) {
    if (name == "derived") continue;  // output only
    json in = {{"title", name}, {"schema", openapi30_schema(sub)}, {"minOccurs", 0}, {"maxOccurs", 1}};
    if (sub.contains("description")) in["description"] = sub["description"];
    inputs[name] = in;
  }
  d["inputs"] = inputs;
  d["outputs"] = {{"result.h5",
                   {{"title", "Result file (HDF5, H5MD layout)"},
                    {"description", "Cell snapshots, observables time series, nutrient snapshots, the spec "
                                    "as given and as resolved, status attribute."},
                    {"schema", {{"type", "string"}, {"contentMediaType", "application/x-hdf5"}}}}}};
  d["x-run-spec-schema"] = schema;  // the whole run spec, JSON Schema 2020-12 (colony schema --scene)
  return d;
}

ResolvedSpec resolve_execute_request(const json& body, const std::string& process_id, const RunLimits& limits) {
  if (!body.is_object()) throw SpecError("", "the request body must be a JSON object");
  if (body.contains("inputs")) {
    // OGC execute request: {"inputs": {...}, "outputs"?, "response"?, "mode"?, "subscriber"?}
    for (const auto& [k, v] : body.items()) {
      if (k == "inputs" || k == "outputs" || k == "response" || k == "subscriber" || k == "mode") continue;
      throw SpecError(k, "unknown member of an execute request (expected inputs, outputs, response, mode, subscriber)");
    }
    if (body.contains("response") && !(body["response"] == "document" || body["response"] == "raw"))
      throw SpecError("response", "must be \"document\" or \"raw\"");
    // Every job runs asynchronously (jobControlOptions: async-execute): "auto" and "async" mean that.
    if (body.contains("mode") && !(body["mode"] == "async" || body["mode"] == "auto"))
      throw SpecError("mode", "must be \"async\" or \"auto\": this server runs every job asynchronously (got " +
                                  body["mode"].dump() + ")");
    if (body.contains("outputs")) {
      if (!body["outputs"].is_object()) throw SpecError("outputs", "must be an object keyed by output id (result.h5)");
      for (const auto& [k, v] : body["outputs"].items()) {
        const auto& names = result_names();
        if (std::find(names.begin(), names.end(), k) == names.end())
          throw SpecError("outputs." + k, "unknown output (this process has: result.h5, result.xmf)");
        if (!v.is_object()) throw SpecError("outputs." + k, "must be an object");
        if (v.contains("transmissionMode") && v["transmissionMode"] != "reference")
          throw SpecError("outputs." + k + ".transmissionMode", "must be \"reference\" (results are files to download)");
      }
    }
    if (!body["inputs"].is_object()) throw SpecError("inputs", "must be a JSON object (the run spec)");
    try {
      return resolve_spec(body["inputs"], process_id, limits);
    } catch (const SpecError& e) {
      throw SpecError(e.path().empty() ? "inputs" : "inputs." + e.path(), e.reason(), e.rule());
    }
  }
  return resolve_spec(body, process_id, limits);
}

const std::vector<std::string>& result_names() {
  static const std::vector<std::string> names = {"result.h5", "result.xmf"};
  return names;
}

}  // namespace colony::api
