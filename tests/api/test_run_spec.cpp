#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "api/run_spec.hpp"

namespace colony::api {
namespace {

using nlohmann::json;

// Expects a SpecError whose path is `path` and whose reason contains `words`.
void expect_error(const json& spec, const std::string& path, const std::string& words) {
  try {
    resolve_spec(spec);
    ADD_FAILURE() << "accepted: " << spec.dump();
  } catch (const SpecError& e) {
    EXPECT_EQ(e.path(), path) << e.what();
    EXPECT_NE(e.reason().find(words), std::string::npos) << e.what();
  }
}

TEST(RunSpec, EmptySpecResolvesToDefaults) {
  const auto r = resolve_spec(json::object());
  EXPECT_EQ(r.resolved["scene"], "strip2d");
  EXPECT_DOUBLE_EQ(r.resolved["params"]["E"].get<double>(), 4e6);
  EXPECT_DOUBLE_EQ(r.resolved["params"]["beta"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(r.resolved["params"]["k"].get<double>(), 5.0);  // beta phi c0 / rho0
  EXPECT_DOUBLE_EQ(r.resolved["params"]["c_half"].get<double>(), 0.1);
  EXPECT_DOUBLE_EQ(r.resolved["numerics"]["dt"].get<double>(), 0.01 * 200 / 4e6);
  EXPECT_TRUE(r.resolved["stop"]["front_distance"].is_null());
  EXPECT_EQ(r.config.scene, SceneKind::Strip2D);
  EXPECT_DOUBLE_EQ(r.config.physics.k, 5.0);
}

TEST(RunSpec, ResolvedSpecIsAFixedPoint) {
  const auto a = resolve_spec({{"scene", "radial2d"}, {"params", {{"k", 12.0}, {"phi", 20}}}});
  EXPECT_DOUBLE_EQ(a.resolved["params"]["beta"].get<double>(), 12.0 / 20.0);
  const auto b = resolve_spec(a.resolved);
  EXPECT_EQ(a.resolved, b.resolved);
}

TEST(RunSpec, DerivedDefaultsFollowTheirInputs) {
  const auto r = resolve_spec({{"params", {{"c0", 3.0}, {"phi", 5.0}}}});
  EXPECT_DOUBLE_EQ(r.resolved["params"]["c_half"].get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(r.resolved["numerics"]["nutrient_dt"].get<double>(), 0.002 / 5.0);
}

TEST(RunSpec, MalformedJson) {
  try {
    resolve_spec_text("{\"scene\": ");
    ADD_FAILURE();
  } catch (const SpecError& e) {
    EXPECT_EQ(e.path(), "");
    EXPECT_NE(e.reason().find("malformed JSON"), std::string::npos);
  }
}

TEST(RunSpec, NotAnObject) { expect_error(json::array({1, 2}), "", "must be a JSON object"); }

TEST(RunSpec, UnknownFields) {
  expect_error({{"sene", "strip2d"}}, "sene", "unknown field");
  expect_error({{"params", {{"Ee", 1}}}}, "params.Ee", "unknown field");
  expect_error({{"numerics", {{"tolerence", 1e-3}}}}, "numerics.tolerence", "unknown field");
}

TEST(RunSpec, StiffIntegratorsAndTheirTolerance) {
  const auto r = api::resolve_spec({{"scene", "radial2d"}, {"numerics", {{"integrator", "ros2"}, {"tolerance", 0.01}}}});
  EXPECT_EQ(r.config.numerics.integrator, IntegratorKind::Ros2);
  EXPECT_DOUBLE_EQ(r.config.numerics.tolerance, 0.01);
  expect_error({{"numerics", {{"integrator", "rkc2"}, {"tolerance", 0}}}}, "numerics.tolerance", "must be > 0");
  expect_error({{"numerics", {{"integrator", "ros2"}, {"cg_max_iterations", 0.5}}}}, "numerics.cg_max_iterations", "must be an integer");
  expect_error({{"scene", "agents1d"}, {"numerics", {{"integrator", "rkc2"}}}}, "numerics.integrator", "explicit_euler, implicit_euler for agents1d");
  expect_error({{"numerics", {{"integrator", "rk4"}}}}, "numerics.integrator", "rkc2");
}

TEST(RunSpec, ToleranceDefaultFollowsTheFrontTheSpecGives) {
  auto tol = [](const json& spec) { return resolve_spec(spec).resolved["numerics"]["tolerance"].get<double>(); };
  auto why = [](const json& spec) { return resolve_spec(spec).resolved["derived"]["tolerance_reason"].get<std::string>(); };
  // Smooth fronts in strip2d and radial2d (rkc1 when beta <= 0.5, rkc2 when beta <= 0.9): the
  // loose tolerance measured to hold.
  EXPECT_EQ(tol({{"scene", "strip2d"}}), 0.1);
  EXPECT_EQ(tol({{"scene", "radial2d"}, {"params", {{"beta", 0.9}}}}), 0.1);
  EXPECT_NE(why({{"scene", "strip2d"}}).find("beta = 0.5 <= 0.5, a smooth front, where rkc1"), std::string::npos);
  EXPECT_NE(why({{"scene", "strip2d"}, {"params", {{"beta", 0.9}}}}).find("beta = 0.9 <= 0.9, a smooth front, where rkc2"),
            std::string::npos);
  // rkc1 asked for where its front speed drifted (beta 0.9: +1.0% at 0.1) gets the tight one.
  const json rkc1_09 = {{"scene", "strip2d"}, {"params", {{"beta", 0.9}}}, {"numerics", {{"integrator", "rkc1"}}}};
  EXPECT_EQ(tol(rkc1_09), 0.03);
  EXPECT_NE(why(rkc1_09).find("rkc1 biased the front speed"), std::string::npos);
  EXPECT_EQ(tol({{"scene", "vertical2d"}, {"numerics", {{"integrator", "rkc1"}}}}), 0.03);
  // Branching fronts, ros2, and vertical2d (not measured at 0.1) keep the tight one.
  EXPECT_EQ(tol({{"scene", "strip2d"}, {"params", {{"beta", 0.95}}}}), 0.03);
  EXPECT_NE(why({{"scene", "strip2d"}, {"params", {{"beta", 2.0}}}}).find("branch"), std::string::npos);
  EXPECT_EQ(tol({{"scene", "strip2d"}, {"numerics", {{"integrator", "ros2"}}}}), 0.03);
  EXPECT_EQ(tol({{"scene", "vertical2d"}, {"numerics", {{"integrator", "rkc2"}}}}), 0.03);
  // A tolerance given is kept, and the reason says so.
  const json given = {{"scene", "strip2d"}, {"numerics", {{"tolerance", 0.02}}}};
  EXPECT_EQ(tol(given), 0.02);
  EXPECT_NE(why(given).find("set by the spec (the default here: 0.1)"), std::string::npos);
  // No reason where the method has no tolerance.
  EXPECT_FALSE(resolve_spec({{"scene", "strip2d"}, {"numerics", {{"integrator", "explicit_euler"}}}})
                   .resolved["derived"].contains("tolerance_reason"));
}

// The integrator default follows the front: rkc1 where its loose tolerance was measured to hold
// (beta <= 0.5), rkc2 above; the resolved spec says which and why.
TEST(RunSpec, IntegratorDefaultFollowsTheFront) {
  auto pick = [](const json& spec) { return resolve_spec(spec).config.numerics.integrator; };
  auto why = [](const json& spec) { return resolve_spec(spec).resolved["derived"]["integrator_reason"].get<std::string>(); };
  EXPECT_EQ(pick({{"scene", "strip2d"}}), IntegratorKind::Rkc1);
  EXPECT_EQ(pick({{"scene", "radial2d"}, {"params", {{"beta", 0.2}}}}), IntegratorKind::Rkc1);
  EXPECT_EQ(pick({{"scene", "radial2d"}, {"params", {{"beta", 0.6}}}}), IntegratorKind::Rkc2);
  EXPECT_EQ(pick({{"scene", "strip2d"}, {"params", {{"beta", 2.0}}}}), IntegratorKind::Rkc2);
  EXPECT_NE(why({{"scene", "strip2d"}}).find("rkc1: beta = 0.5 <= 0.5"), std::string::npos);
  EXPECT_NE(why({{"scene", "strip2d"}, {"params", {{"beta", 0.9}}}}).find("rkc2: beta = 0.9 > 0.5"), std::string::npos);
  EXPECT_NE(why({{"scene", "radial2d"}, {"numerics", {{"integrator", "rkc2"}}}}).find("set by the spec (the default here: rkc1)"),
            std::string::npos);
  // rkc1's own damping default (rkc2 keeps 0.5).
  EXPECT_EQ(resolve_spec({{"scene", "strip2d"}}).config.numerics.rkc_damping, 0.15);
  EXPECT_EQ(resolve_spec({{"scene", "strip2d"}, {"numerics", {{"integrator", "rkc2"}}}}).config.numerics.rkc_damping, 0.5);
  EXPECT_EQ(pick({{"scene", "vertical2d"}}), IntegratorKind::AdaptiveEuler);
  EXPECT_FALSE(resolve_spec({{"scene", "vertical2d"}}).resolved["derived"].contains("integrator_reason"));
  expect_error({{"scene", "agents1d"}, {"numerics", {{"integrator", "rkc1"}}}}, "numerics.integrator", "explicit_euler, implicit_euler for agents1d");
}

// The skin default per method (the engine's list and retries depend on it; the physics does not).
TEST(RunSpec, SkinDefaultFollowsTheMethod) {
  auto skin = [](const json& numerics) {
    return resolve_spec({{"scene", "radial2d"}, {"numerics", numerics}}).config.numerics.skin;
  };
  EXPECT_EQ(skin(json::object()), 2.4);  // rkc1, the default there: a radial colony's list builds cost most
  EXPECT_EQ(skin({{"integrator", "rkc2"}}), 1.6);
  EXPECT_EQ(resolve_spec({{"scene", "strip2d"}}).config.numerics.skin, 1.6);  // rkc1 on a strip
  EXPECT_EQ(skin({{"integrator", "ros2"}}), 1.0);
  EXPECT_EQ(skin({{"integrator", "explicit_euler"}}), 0.3);
  EXPECT_EQ(skin({{"integrator", "rkc2"}, {"skin", 0.7}}), 0.7);
}

TEST(RunSpec, NutrientModelAndItsCriterion) {
  // Defaults: neither ratio is small, the field is time-stepped, and the resolved spec says why.
  const auto d = api::resolve_spec({{"scene", "strip2d"}});
  EXPECT_EQ(d.resolved["numerics"]["nutrient_model"], "time_stepped");
  EXPECT_FALSE(d.config.numerics.quasi_static_nutrient);
  EXPECT_NEAR(d.resolved["derived"]["nutrient_relaxation_ratio"].get<double>(), (1 / 1.1) / 0.5, 1e-12);
  EXPECT_GT(d.resolved["derived"]["nutrient_supply_ratio"].get<double>(), 1.0);
  EXPECT_NE(d.resolved["derived"]["nutrient_model_reason"].get<std::string>().find("must be time-stepped"), std::string::npos);
  // Where quasi-static holds the reason says so, and asking for it switches the engine over.
  const json fast = {{"scene", "strip2d"}, {"params", {{"beta", 10}, {"D", 1e4}}}, {"numerics", {{"nutrient_ahead", 10}}}};
  const auto f = api::resolve_spec(fast);
  EXPECT_LT(f.resolved["derived"]["nutrient_supply_ratio"].get<double>(), 0.1);
  EXPECT_NE(f.resolved["derived"]["nutrient_model_reason"].get<std::string>().find("quasi-static holds"), std::string::npos);
  json asked = fast;
  asked["numerics"]["nutrient_model"] = "quasi_static";
  EXPECT_TRUE(api::resolve_spec(asked).config.numerics.quasi_static_nutrient);
  expect_error({{"scene", "radial2d"}, {"numerics", {{"nutrient_model", "quasi_static"}}}}, "numerics.nutrient_model", "only for scene strip2d");
  expect_error({{"numerics", {{"nutrient_model", "steady"}}}}, "numerics.nutrient_model", "must be one of");
}

TEST(RunSpec, WrongTypes) {
  expect_error({{"params", {{"E", "big"}}}}, "params.E", "must be a number");
  expect_error({{"seed", 1.5}}, "seed", "must be an integer");
  expect_error({{"stop", {{"cells", 10.5}}}}, "stop.cells", "must be an integer");
  expect_error({{"output", {{"nutrient_snapshots", 1}}}}, "output.nutrient_snapshots", "true or false");
  expect_error({{"params", 3}}, "params", "must be an object");
  expect_error({{"scene", 2}}, "scene", "must be a string");
  expect_error({{"params", {{"E", nullptr}}}}, "params.E", "must not be null");
}

TEST(RunSpec, OutOfRange) {
  expect_error({{"params", {{"E", -1}}}}, "params.E", "must be > 0 Pa (got -1)");
  expect_error({{"params", {{"E", 0}}}}, "params.E", "must be > 0");
  expect_error({{"params", {{"division_noise", 0.7}}}}, "params.division_noise", "must be <= 0.5");
  expect_error({{"stop", {{"time", 0}}}}, "stop.time", "must be > 0 h");
  expect_error({{"seed", -3}}, "seed", "must be >= 0");
}

TEST(RunSpec, BadChoices) {
  expect_error({{"scene", "strip3d"}}, "scene", "must be one of");
  expect_error({{"numerics", {{"integrator", "rk4"}}}}, "numerics.integrator", "must be one of");
}

TEST(RunSpec, KAndBetaAreOneOrTheOther) {
  expect_error({{"params", {{"k", 1.0}, {"beta", 0.9}}}}, "params", "exactly one of k and beta");
  EXPECT_NO_THROW(resolve_spec({{"params", {{"k", 5.0}, {"beta", 0.5}}}}));  // consistent
}

TEST(RunSpec, SceneSpecificFields) {
  expect_error({{"scene", "radial2d"}, {"params", {{"width", 50}}}}, "params.width", "only for scene strip2d");
  expect_error({{"params", {{"width", 9}}}}, "params.width", "must be >= 20");
  expect_error({{"params", {{"width", 20}, {"aspect_ratio", 12}}}}, "params.width", "at least 2 x");
}

TEST(RunSpec, EveryRungOfTheLadderResolvesWithItsOwnFields) {
  for (const auto& scene : scene_names()) {
    const auto r = resolve_spec({{"scene", scene}});
    EXPECT_EQ(scene_name(r.config.scene), scene);
    EXPECT_EQ(resolve_spec(r.resolved).resolved, r.resolved) << scene;  // fixed point
  }
  const auto a = resolve_spec({{"scene", "agents1d"}});
  EXPECT_EQ(a.resolved["numerics"]["integrator"], "implicit_euler");
  EXPECT_DOUBLE_EQ(a.resolved["numerics"]["dt"].get<double>(), 0.001 / 10);
  EXPECT_EQ(a.resolved["numerics"]["freeze"], false);
  EXPECT_FALSE(a.resolved["numerics"].contains("skin"));
  const auto c = resolve_spec({{"scene", "continuum1d-incompressible"}});
  EXPECT_FALSE(c.resolved["params"].contains("E"));  // no mechanics in the incompressible model
  EXPECT_FALSE(c.resolved["stop"].contains("cells"));
  const auto v = resolve_spec({{"scene", "vertical2d"}});
  EXPECT_DOUBLE_EQ(v.config.physics.substrate_adhesion, 2000);
}

TEST(RunSpec, FieldsOfOtherRungsAreRejectedByName) {
  expect_error({{"scene", "continuum1d-incompressible"}, {"params", {{"E", 1e6}}}}, "params.E", "only for scenes");
  expect_error({{"scene", "strip2d"}, {"numerics", {{"domain_length", 100}}}}, "numerics.domain_length", "only for scenes");
  expect_error({{"scene", "radial2d"}, {"params", {{"cell_adhesion", 1}}}}, "params.cell_adhesion", "only for scene vertical2d");
  expect_error({{"scene", "strip2d"}, {"numerics", {{"integrator", "implicit_euler"}}}}, "numerics.integrator", "rkc1, ros2 for strip2d");
  expect_error({{"scene", "agents1d"}, {"numerics", {{"integrator", "adaptive_euler"}}}}, "numerics.integrator", "explicit_euler, implicit_euler for agents1d");
  expect_error({{"scene", "agents1d"}, {"numerics", {{"domain_length", 100}, {"initial_length", 60}}}}, "numerics.initial_length",
               "below domain_length");
  expect_error({{"scene", "agents1d"}, {"numerics", {{"initial_length", 2}}}}, "numerics.initial_length", "at least one cell");
  expect_error({{"scene", "continuum1d-compressible"}, {"numerics", {{"domain_length", 50}, {"grid_spacing", 10}, {"initial_length", 1}, {"domain_margin", 1}}}},
               "numerics.grid_spacing", "at least 10 nodes");
}

TEST(RunSpec, SceneOverrideFromTheCaller) {
  EXPECT_EQ(resolve_spec(json::object(), std::string("radial2d")).config.scene, SceneKind::Radial2D);
  try {
    resolve_spec({{"scene", "strip2d"}}, std::string("radial2d"));
    ADD_FAILURE();
  } catch (const SpecError& e) {
    EXPECT_EQ(e.path(), "scene");
  }
}

TEST(RunSpec, SchemaComesFromTheSameTable) {
  const json s = json_schema();
  EXPECT_EQ(s["additionalProperties"], false);
  const json& E = s["properties"]["params"]["properties"]["E"];
  EXPECT_EQ(E["type"], "number");
  EXPECT_EQ(E["exclusiveMinimum"], 0.0);
  EXPECT_EQ(E["default"], 4e6);
  EXPECT_EQ(E["x-unit"], "Pa");
  // Every table field is in the schema and vice versa.
  std::size_t n = 0;
  for (const auto& f : field_definitions()) {
    ++n;
    const json& props = f.section.empty() ? s["properties"] : s["properties"][f.section]["properties"];
    EXPECT_TRUE(props.contains(f.name)) << f.path();
  }
  std::size_t m = 0;
  for (const auto& [k, v] : s["properties"].items()) {
    if (v.contains("properties")) m += v["properties"].size();
    else if (k != "derived") ++m;
  }
  EXPECT_EQ(n, m);
  // A per-scene schema leaves out what does not apply.
  EXPECT_FALSE(json_schema(std::string("radial2d"))["properties"]["params"]["properties"].contains("width"));
}

TEST(RunSpec, DocsSpecMdIsTheGeneratedReference) {
  std::ifstream in(COLONY_SOURCE_DIR "/docs/SPEC.md");
  ASSERT_TRUE(in) << "docs/SPEC.md missing: regenerate with build/bin/colony spec-doc > docs/SPEC.md";
  std::stringstream s;
  s << in.rdbuf();
  EXPECT_EQ(s.str(), spec_reference_markdown()) << "regenerate: build/bin/colony spec-doc > docs/SPEC.md";
}

}  // namespace
}  // namespace colony::api
