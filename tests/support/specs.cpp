#include "tests/support/specs.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>

namespace colony::test {

RunConfig config_for(const std::string& scene, const nlohmann::json& patch) {
  nlohmann::json spec = {{"scene", scene}, {"seed", 3}};
  if (scene == "strip2d") spec["params"] = {{"width", 30}};
  spec["output"] = {{"metrics_interval", 0.01}, {"snapshot_interval", 0.05}};
  spec.merge_patch(patch);
  return api::resolve_spec(spec).config;
}

std::string temp_path(const std::string& stem) {
  static std::atomic<int> n{0};
  return (std::filesystem::temp_directory_path() /
          ("colony_test_" + std::to_string(::getpid()) + "_" + std::to_string(n++) + "_" + stem))
      .string();
}

}  // namespace colony::test
