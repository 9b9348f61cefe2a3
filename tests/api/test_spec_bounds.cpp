// Stop conditions that mean what they say, hostile JSON text, and the resource bounds a spec is
// checked against before anything runs (issue 27). Each test fails without its fix.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <string>

#include "api/json_input.hpp"
#include "api/run_spec.hpp"
#include "api/runner.hpp"

namespace colony::api {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

SpecError error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const SpecError& e) {
    return e;
  }
  ADD_FAILURE() << "no SpecError";
  return SpecError("?", "?");
}

TEST(StopConditions, TheOnesTheSpecNamesAreTheOnesThatApply) {
  // Named: only cells. stop.time must not default to 1 h (it stopped at 2,706 cells).
  const auto cells = resolve_spec({{"stop", {{"cells", 100000}}}});
  EXPECT_TRUE(cells.resolved["stop"]["time"].is_null());
  EXPECT_FALSE(cells.config.stop.has_time());
  EXPECT_EQ(cells.config.stop.cells, 100000);
  // Named: only time. No cell stop (the runner's cell limit still bounds it).
  const auto time = resolve_spec({{"scene", "radial2d"}, {"stop", {{"time", 2.0}}}});
  EXPECT_TRUE(time.resolved["stop"]["cells"].is_null());
  EXPECT_FALSE(time.config.stop.has_cells());
  EXPECT_DOUBLE_EQ(time.config.stop.time, 2.0);
  // Named none: both defaults.
  const auto none = resolve_spec(json::object());
  EXPECT_DOUBLE_EQ(none.resolved["stop"]["time"].get<double>(), 1.0);
  EXPECT_EQ(none.resolved["stop"]["cells"].get<int>(), 100000);
  // A resolved spec resolves to itself in every case.
  for (const auto* r : {&cells, &time, &none}) EXPECT_EQ(resolve_spec(r->resolved).resolved, r->resolved);
  // A stop block that names nothing but nulls is an error, not an unbounded run.
  const SpecError e = error_of([] { resolve_spec({{"stop", {{"time", nullptr}}}}); });
  EXPECT_EQ(e.path(), "stop");
  EXPECT_EQ(e.rule(), "stop-named");
}

TEST(StopConditions, ACellStopEndsTheRunAtThatManyCells) {
  const fs::path out = fs::temp_directory_path() / ("colony_cells_stop_" + std::to_string(::getpid()) + ".h5");
  const auto spec = resolve_spec({{"scene", "radial2d"}, {"stop", {{"cells", 300}}}});
  const RunOutcome o = run_to_file(spec, out.string(), nullptr, 1);
  fs::remove(out);
  EXPECT_EQ(o.status, RunStatus::Successful);
  EXPECT_EQ(o.message, "reached stop.cells");
  EXPECT_GE(o.cells, 300);
  EXPECT_LT(o.cells, 330);  // divisions within one growth step
  EXPECT_GT(o.time, 0.0);
}

TEST(JsonInput, NumbersOutOfADoublesRangeNameTheirField) {
  for (const char* text : {R"({"params": {"phi": 1e400}})", R"({"params": {"phi": -1e309}})"}) {
    const SpecError e = error_of([&] { resolve_spec_text(text); });
    EXPECT_EQ(e.path(), "params.phi") << text;
    EXPECT_NE(e.reason().find("out of range"), std::string::npos) << e.what();
  }
  const SpecError in_array = error_of([] { parse_json(R"({"a": [1, 2, 1e999]})"); });
  EXPECT_EQ(in_array.path(), "a[2]");
}

TEST(JsonInput, DeepNestingIsRefusedBeforeItIsBuilt) {
  // 70,000 levels inside the otherwise ignored derived block crashed colonyd (stack overflow).
  const std::string deep = "{\"derived\": {\"x\": " + std::string(70000, '[') + std::string(70000, ']') + "}}";
  const auto t0 = std::chrono::steady_clock::now();
  const SpecError e = error_of([&] { resolve_spec_text(deep); });
  EXPECT_NE(e.reason().find("nested deeper than"), std::string::npos) << e.what();
  EXPECT_EQ(e.path().rfind("derived.x[0]", 0), 0u) << e.path();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  // A spec's own depth (3) and an execute request around it (4) are well inside the bound.
  EXPECT_NO_THROW(parse_json(R"({"inputs": {"params": {"E": 1}}, "outputs": {"result.h5": {}}})"));
}

TEST(JsonInput, MalformedTextSaysWhere) {
  const SpecError e = error_of([] { parse_json("{\"scene\": "); });
  EXPECT_EQ(e.path(), "");
  EXPECT_NE(e.reason().find("malformed JSON at byte"), std::string::npos) << e.what();
}

TEST(RunSpecSchema, IntegralNumbersAreIntegersAsInJsonSchema) {
  const auto r = resolve_spec({{"seed", 7.0}, {"stop", {{"cells", 1e3}}}});
  EXPECT_TRUE(r.resolved["seed"].is_number_integer());
  EXPECT_EQ(r.resolved["seed"].get<int>(), 7);
  EXPECT_EQ(r.config.stop.cells, 1000);
  EXPECT_EQ(error_of([] { resolve_spec({{"seed", 1.5}}); }).path(), "seed");
}

TEST(RunSpecSchema, ASceneSchemaDefaultsToItsOwnScene) {
  for (const auto& sc : scene_names()) {
    const json p = json_schema(sc)["properties"]["scene"];
    EXPECT_EQ(p["default"], sc);
    EXPECT_EQ(p["enum"], json::array({sc}));
  }
  // The integrators a scene offers are its schema's enum, not a check beyond it.
  EXPECT_EQ(json_schema("agents1d")["properties"]["numerics"]["properties"]["integrator"]["enum"],
            json::array({"explicit_euler", "implicit_euler"}));
}

TEST(RunSpec, TheDerivedBlockIsNeverKeptAsGiven) {
  const auto r = resolve_spec({{"derived", {{"junk", std::string(1000, 'x')}}}});
  EXPECT_FALSE(r.given.contains("derived"));
  EXPECT_EQ(r.config.spec_json.find("junk"), std::string::npos);
  EXPECT_EQ(error_of([] { resolve_spec({{"derived", 5}}); }).path(), "derived");
}

TEST(ResourceLimits, WhatASpecFixesInAdvanceIsCheckedBeforeItRuns) {
  RunLimits lim;
  lim.cells = 200000;
  lim.wall_seconds = 60;
  lim.origin = "the test's limits";
  auto rule = [&](const json& spec) { return error_of([&] { resolve_spec(spec, std::nullopt, lim); }); };
  SpecError e = rule({{"scene", "radial2d"}, {"stop", {{"cells", 4000000000000.0}}}});
  EXPECT_EQ(e.path(), "stop.cells");  // beyond the schema's maximum: a plain range error
  e = rule({{"scene", "radial2d"}, {"stop", {{"cells", 500000}}}});
  EXPECT_EQ(e.rule(), "limit-cells");
  EXPECT_NE(e.reason().find("the test's limits"), std::string::npos);
  EXPECT_EQ(rule({{"stop", {{"wall_seconds", 120}}}}).rule(), "limit-wall");
  // A 2e8-point grid (3.4 GiB) and a 1e8-node 1D continuum (4 GiB in 15 s).
  EXPECT_EQ(rule({{"params", {{"width", 1e5}}}, {"numerics", {{"grid_spacing", 0.1}}}}).rule(), "limit-grid");
  EXPECT_EQ(rule({{"scene", "continuum1d-incompressible"}, {"numerics", {{"domain_length", 1e7}, {"grid_spacing", 0.1}}}}).path(),
            "numerics.grid_spacing");
  // A snapshot every 1e-6 h for 1e3 h, metrics likewise.
  EXPECT_EQ(rule({{"stop", {{"time", 1e3}}}, {"output", {{"snapshot_interval", 1e-3}}}}).rule(), "limit-snapshots");
  EXPECT_EQ(rule({{"stop", {{"time", 1e3}}}, {"output", {{"metrics_interval", 1e-4}, {"snapshot_interval", 1}}}}).rule(), "limit-samples");
  // Below the shortest interval a run can honour.
  EXPECT_EQ(rule({{"output", {{"metrics_interval", 1e-300}}}}).path(), "output.metrics_interval");
  // The limits are the runner's: they do not change the resolved spec.
  EXPECT_EQ(resolve_spec(json::object(), std::nullopt, lim).resolved, resolve_spec(json::object()).resolved);
}

TEST(ResourceLimits, ACellLimitStopsATimeStoppedRunCleanlyAndSaysSo) {
  const fs::path out = fs::temp_directory_path() / ("colony_limit_" + std::to_string(::getpid()) + ".h5");
  RunLimits lim;
  lim.cells = 200;
  lim.origin = "the test's limits";
  const auto spec = resolve_spec({{"scene", "radial2d"}, {"stop", {{"time", 100.0}}}}, std::nullopt, lim);
  const RunOutcome o = run_to_file(spec, out.string(), nullptr, 1);
  const bool written = fs::exists(out);
  fs::remove(out);
  EXPECT_EQ(o.status, RunStatus::LimitReached);
  EXPECT_NE(o.message.find("limit of 200 cells (the test's limits)"), std::string::npos) << o.message;
  EXPECT_TRUE(written);  // partial result kept
  EXPECT_LT(o.time, 100.0);
}

TEST(ResourceLimits, TheShortestSampleIntervalDoesNotHangTheScheduler) {
  // metrics_interval 1e-300 hung the worker: next += interval never moved past t. At the
  // shortest allowed interval every step samples once, and the run ends.
  const fs::path out = fs::temp_directory_path() / ("colony_interval_" + std::to_string(::getpid()) + ".h5");
  const auto spec = resolve_spec({{"scene", "continuum1d-incompressible"}, {"stop", {{"time", 0.005}}},
                                  {"output", {{"metrics_interval", 1e-6}, {"snapshot_interval", 1e-6}}}});
  const auto t0 = std::chrono::steady_clock::now();
  const RunOutcome o = run_to_file(spec, out.string(), nullptr, 1);
  fs::remove(out);
  EXPECT_EQ(o.status, RunStatus::Successful) << o.message;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 60.0);
}

}  // namespace
}  // namespace colony::api
