// A sweep: one base run spec, varied along axes and over seeds, and the summary of its runs.
// This is the one place a sweep spec is parsed and checked (every child run spec is resolved
// here, before anything is queued) and where a run's result becomes the numbers a sweep reports
// (front speed, roughness, final cells, wall time, each with its uncertainty). The daemon and
// `colony sweep` both use it; it knows nothing of HTTP or of where the runs execute.
//
// The spec (docs/SWEEPS.md has the reference):
//   {"base": {run spec},
//    "axes": [{"field": "params.E", "values": [1e6, 4e6]},
//             {"field": "params.beta", "range": {"from": 0.5, "to": 2, "count": 4, "spacing": "log"}}],
//    "combine": "grid" | "zip",        default grid (zip: the axes' i-th values together)
//    "seeds": 3,                        runs per point, seeds first_seed, first_seed + 1, ...
//    "first_seed": 1,                   default: the base spec's seed, or 1
//    "observables": ["front_speed", "roughness", "final_cells", "wall_seconds"],   default: all
//    "window": {"from": 0.5, "to": 1}}  fraction of each run's time that fits and means use
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/run_spec.hpp"

namespace colony::api {

struct SweepLimits {
  int max_children = 1000;  // runs one sweep may make (colonyd --max-sweep-runs)
};

struct SweepAxis {
  std::string field;                 // a run spec path: "params.E"
  std::vector<nlohmann::json> values;
};

struct SweepChild {
  int index = 0;          // 0.. in the order they are queued: point-major, seeds innermost
  int point = 0;          // which combination of axis values
  nlohmann::json axes;    // {"params.E": 4e6, ...}
  std::int64_t seed = 1;
  ResolvedSpec spec;      // the child's run spec, resolved (spec.given: what is submitted)
};

struct Sweep {
  nlohmann::json given;
  nlohmann::json resolved;  // every field filled in, the axes' values listed, without the children
  std::string scene;
  std::vector<SweepAxis> axes;
  bool zip = false;
  int seeds = 1;
  std::int64_t first_seed = 1;
  std::vector<std::string> observables;
  double window_from = 0.5, window_to = 1.0;
  int points = 0;
  std::vector<SweepChild> children;
};

// Throws SpecError naming the field ("axes[1].range.count"); a child that fails its run spec's
// checks names the child and the field: "children[7].params.E" with the reason saying the
// child's axis values and seed. `limits`: the runner's, as for resolve_spec.
Sweep resolve_sweep(const nlohmann::json& given, const RunLimits& limits = RunLimits{},
                    const SweepLimits& sweep_limits = SweepLimits{});
Sweep resolve_sweep_text(const std::string& text, const RunLimits& limits = RunLimits{},
                         const SweepLimits& sweep_limits = SweepLimits{});

// The observables a sweep can report, and JSON Schema of the sweep spec (the OGC process input).
const std::vector<std::string>& sweep_observable_names();
nlohmann::json sweep_schema();

// The OGC process "sweep": its summary and description (inputs: the sweep spec's members).
nlohmann::json sweep_process_summary();
nlohmann::json sweep_process_description();
// The body of POST /processes/sweep/execution: {"inputs": sweep spec} (OGC) or the sweep spec
// itself. Throws SpecError naming the field (inputs.axes[0].field, ...).
Sweep resolve_sweep_request(const nlohmann::json& body, const RunLimits& limits = RunLimits{},
                            const SweepLimits& sweep_limits = SweepLimits{});
// What a sweep's job offers under /results: summary.json, summary.csv, aggregate.csv.
const std::vector<std::string>& sweep_result_names();

// What the summary needs to know of one child run.
struct ChildState {
  std::string status;       // OGC status (accepted, running, successful, failed, dismissed)
  std::string result_file;  // "" or missing: no result (yet)
  std::string job;          // the child's job id ("" outside the daemon)
};

// The summary of a sweep: {"sweep": {...}, "runs": [one per child], "points": [one per axis
// point, aggregated over the seeds whose run succeeded: mean, standard error, n]}. Reads each
// finished child's result file (a file that cannot be read gives that run's "error").
nlohmann::json sweep_summary(const Sweep& sweep, const std::vector<ChildState>& children);
// One row per run: index, the axis fields, seed, status, each observable and its error.
std::string summary_csv(const nlohmann::json& summary);
// One row per point: the axis fields, n, each observable's mean and standard error.
std::string aggregate_csv(const nlohmann::json& summary);

// The observables of one result file, over the sweep's window: {"front_speed": {"value",
// "error", "unit", "window"}, ...} (null where a run does not measure one).
nlohmann::json run_observables(const std::string& result_file, const std::vector<std::string>& names,
                               double window_from, double window_to);

}  // namespace colony::api
