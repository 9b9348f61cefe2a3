// From a resolved run spec to a result file: what the command-line runner and the daemon's
// workers both call. Knows nothing of HTTP.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>

#include "api/run_spec.hpp"
#include "engine/core/run.hpp"

namespace colony::api {

// The output's work folder holds a checkpoint of another spec: refused, never mixed.
class ResumeConflict : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct FileRunOptions {
  bool fresh = false;  // start over even when a checkpoint of this spec is there
  // A checkpoint of another spec: throw ResumeConflict (colony run), or start over (the daemon:
  // its job's spec is the spec, so such a checkpoint is an older build's).
  bool refuse_other_spec = true;
  // What the runner has to say: that it resumes, from where, and every checkpoint it refused.
  std::function<void(const std::string&)> note;
};

// Runs the spec and writes `output_path` atomically (docs/ARCHITECTURE.md, "Checkpoints"),
// whatever the outcome (successful, unstable or cancelled), and its XDMF sidecar beside it (the
// same name, .xmf). A checkpoint of the same spec in the output's work folder is resumed from
// (unless fresh); a damaged one is refused, naming why, and the one before it tried, or the run
// starts over. Suspended (RunObserver::suspend_requested): the work folder is kept, nothing is
// committed. threads <= 0: OpenMP's default.
RunOutcome run_to_file(const ResolvedSpec& spec, const std::string& output_path, RunObserver* observer,
                       int threads = 0, const FileRunOptions& options = {});

// The spec a continuation of `parent_file` runs: the parent's resolved spec with a new stop
// (the whole stop object replaced), checked like any spec. Throws SpecError (stop: a condition
// the parent has already met) or std::runtime_error (not a result file, no final state).
ResolvedSpec continuation_spec(const std::string& parent_file, const nlohmann::json& stop,
                               const RunLimits& limits = RunLimits{});

// Goes on from the state `parent_file` ended in, to the new spec's stop, into a new file whose
// first frame is that state; /parameters/parent names the parent (its file, `parent_job` if any,
// its last step and time). The parent file is only read.
RunOutcome continue_to_file(const std::string& parent_file, const std::string& parent_job, const ResolvedSpec& spec,
                            const std::string& output_path, RunObserver* observer, int threads = 0,
                            const FileRunOptions& options = {});

// A time (seconds since the Unix epoch) as RFC 3339 UTC to the second: 2026-12-24T21:58:31Z.
std::string utc_rfc3339(double unix_seconds);

// The resolved spec as checkpoints record it: what must match for a run to resume (the
// checkpoint interval may differ, it changes no result).
std::string resume_key(const nlohmann::json& resolved);

}  // namespace colony::api
