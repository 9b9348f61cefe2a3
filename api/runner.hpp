// From a resolved run spec to a result file: what the command-line runner and the daemon's
// workers both call. Knows nothing of HTTP.
#pragma once

#include <string>

#include "api/run_spec.hpp"
#include "engine/run.hpp"

namespace colony::api {

// Runs the spec and writes `output_path` atomically (temporary name, then rename), whatever the
// outcome (successful, unstable or cancelled), and its XDMF sidecar beside it (the same name,
// .xmf). threads <= 0: OpenMP's default.
RunOutcome run_to_file(const ResolvedSpec& spec, const std::string& output_path,
                       RunObserver* observer, int threads = 0);

}  // namespace colony::api
