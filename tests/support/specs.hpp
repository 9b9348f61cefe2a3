// Small, fast run specs for tests: every scene usable in a few lines.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "api/run_spec.hpp"
#include "engine/core/config.hpp"

namespace colony::test {

// Resolves `patch` (merged over a small default spec for `scene`) through the real run spec.
RunConfig config_for(const std::string& scene, const nlohmann::json& patch = nlohmann::json::object());
// A unique path under the system temporary directory.
std::string temp_path(const std::string& stem);

}  // namespace colony::test
