// The run spec: the one place where a JSON run description is parsed, checked, completed with
// defaults and turned into the engine's typed RunConfig. The field table in run_spec.cpp is the
// single definition: the checks, the defaults, the resolved spec and the JSON Schema all come
// from it.
#pragma once

#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/core/config.hpp"

namespace colony::api {

// A bad spec: `path` is the JSON path of the offending field ("params.E"), `reason` says why.
// `rule` names a check that needs several fields at once (or the runner's limits), which a JSON
// Schema cannot say; "" for a check the schema states too (json_schema lists the rules under
// x-cross-field-rules, so a validator and this checker agree on everything else).
class SpecError : public std::runtime_error {
 public:
  SpecError(std::string path, std::string reason, std::string rule = "")
      : std::runtime_error(path.empty() ? reason : path + ": " + reason),
        path_(std::move(path)), reason_(std::move(reason)), rule_(std::move(rule)) {}
  const std::string& path() const { return path_; }
  const std::string& reason() const { return reason_; }
  const std::string& rule() const { return rule_; }

 private:
  std::string path_, reason_, rule_;
};

enum class FieldType { Number, Integer, String, Boolean };

struct FieldDef {
  std::string section;  // "" (top level), "params", "numerics", "stop" or "output"
  std::string name;
  FieldType type = FieldType::Number;
  std::string unit;  // "" for dimensionless
  std::string description;
  std::optional<double> minimum, maximum;
  bool exclusive_minimum = false;
  std::vector<std::string> choices;  // allowed strings (empty: free text, see max_length)
  std::size_t max_length = 0;        // free text: printable ASCII, at most this many characters
  // Allowed strings by scene, where they differ (numerics.integrator); empty: `choices`.
  std::function<std::vector<std::string>(const std::string& scene)> scene_choices;
  bool nullable = false;             // null means "no limit"
  std::vector<std::string> scenes;   // empty: every scene
  nlohmann::json fixed_default;      // used when no rule is given
  std::string default_rule;          // words for the schema, when the default is derived
  // Derived default from the fields resolved before this one (table order).
  std::function<nlohmann::json(const nlohmann::json& resolved)> derived_default;
  bool optional_pair = false;        // k and beta: exactly one of them is given
  std::string path() const { return section.empty() ? name : section + "." + name; }
};

const std::vector<FieldDef>& field_definitions();
const std::vector<std::string>& scene_names();
// Scenes this build can run (a subset of scene_names() while the model ladder grows).
bool scene_runnable(const std::string& scene);

struct ResolvedSpec {
  nlohmann::json given;     // as the user wrote it
  nlohmann::json resolved;  // every field filled in, k and beta both, plus "derived"
  RunConfig config;
};

// Throws SpecError. `scene_override`: the scene named by the caller (an HTTP process id); a spec
// that names another scene is an error. `limits`: the runner's safety bounds; a spec that would
// exceed one it fixes in advance (grid points, sample counts, a named cell count or wall time)
// is refused here, before anything runs. They are the runner's, not the spec's: the resolved
// spec (and so the result file) does not depend on them.
ResolvedSpec resolve_spec(const nlohmann::json& given,
                          const std::optional<std::string>& scene_override = std::nullopt,
                          const RunLimits& limits = RunLimits{});
// Parses text first (api/json_input.hpp: depth-bounded, errors name the field).
ResolvedSpec resolve_spec_text(const std::string& text,
                               const std::optional<std::string>& scene_override = std::nullopt,
                               const RunLimits& limits = RunLimits{});

// JSON Schema (2020-12) of the run spec; restricted to one scene's fields when given.
nlohmann::json json_schema(const std::optional<std::string>& scene = std::nullopt);

// The human reference of every field (docs/SPEC.md is this text; a test keeps them equal).
std::string spec_reference_markdown();

}  // namespace colony::api
