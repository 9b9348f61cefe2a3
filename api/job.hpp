// A run as the daemon sees it: JSON in, JSON reports out. This is the only place where the
// engine's Progress and Metrics become JSON and where a scene is described as an OGC process,
// so that server/ needs to know nothing of physics.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/run_spec.hpp"

namespace colony::api {

// What a running job tells its owner. Called on the worker's thread.
class JobReporter {
 public:
  virtual ~JobReporter() = default;
  // {"fraction", "step", "cells", "time", "wall_seconds", "eta_seconds", "cell_steps"}
  virtual void progress(const nlohmann::json&) {}
  // One metrics sample (the names of /observables in the result file), at output.metrics_interval.
  virtual void metrics(const nlohmann::json&) {}
  // A snapshot was written to `file` (the result's temporary name while the run goes on).
  virtual void snapshot(const std::string& /*file*/) {}
  // Polled every step: true stops the run (partial result kept, status "cancelled").
  virtual bool cancel_requested() { return false; }
  // Polled every step: true stops the run to be resumed (status "suspended": a checkpoint is
  // taken, nothing is committed; run_job of the same spec and file goes on from it).
  virtual bool suspend_requested() { return false; }
  // A checkpoint was taken: {"taken" (RFC 3339 UTC), "step", "time", "attempt"}.
  virtual void checkpoint(const nlohmann::json&) {}
  // The run resumed from a checkpoint: every metrics sample up to it (what the result holds),
  // in place of whatever was reported before, and the snapshots `file` (the temporary name)
  // holds complete.
  virtual void resumed(const nlohmann::json& /*checkpoint*/, const std::vector<nlohmann::json>& /*samples*/,
                       const std::string& /*file*/, int /*frames*/) {}
  // What the runner has to say (resuming, a refused checkpoint).
  virtual void note(const std::string&) {}
};

struct JobOutcome {
  std::string status;   // "successful", "unstable", "cancelled", "limit_reached" or "suspended"
  std::string message;  // why it stopped
  nlohmann::json summary;  // steps, cells, time, wall_seconds
};

// Runs a resolved spec to `output_path` (written atomically). threads <= 0: OpenMP's default.
// Throws std::exception on an internal failure (the result file is then not created).
// A checkpoint of the same spec in the output's work folder is resumed from (a damaged one, or
// one of another spec, is noted and the run starts over).
JobOutcome run_job(const ResolvedSpec& spec, const std::string& output_path, JobReporter& reporter,
                   int threads);
// A continuation: from the final state of `parent_file` (the result of job `parent_job`) under
// the new spec (continuation_spec), to a new file.
JobOutcome continue_job(const std::string& parent_file, const std::string& parent_job, const ResolvedSpec& spec,
                        const std::string& output_path, JobReporter& reporter, int threads);

// The processes a daemon offers: one per runnable scene.
std::vector<std::string> process_ids();
// OGC API - Processes description of one process (id, title, inputs with their JSON Schema,
// outputs, jobControlOptions). Throws std::out_of_range for an unknown id.
nlohmann::json process_description(const std::string& id);
// A JSON Schema (2020-12, as json_schema() writes it) in the dialect OGC API - Processes 1.0
// prescribes for process inputs and OpenAPI 3.0 for its documents: the OpenAPI 3.0 Schema
// Object. One type (nullable for "or null"), a boolean exclusiveMinimum beside minimum, enum
// for const, no extension or 2020-12-only keywords (the per-scene if/then is dropped: each
// process's own inputs say their scene's fields). `colony schema` keeps the full 2020-12 form.
nlohmann::json openapi30_schema(const nlohmann::json& schema);
// Short form for the process list.
nlohmann::json process_summary(const std::string& id);

// The body of POST /processes/{id}/execution: either {"inputs": {...run spec...}} (OGC) or the
// run spec itself. Throws SpecError naming the field. `limits`: the daemon's (resolve_spec).
ResolvedSpec resolve_execute_request(const nlohmann::json& body, const std::string& process_id,
                                     const RunLimits& limits = RunLimits{});

// The file names a finished job offers for download (in its own folder).
const std::vector<std::string>& result_names();

}  // namespace colony::api
