// The sweep spec: expansion (grid, zip, ranges, seeds), the checks that name the field or the
// run, and the summary's numbers against values computed here from the same series.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numeric>

#include "api/runner.hpp"
#include "api/sweep.hpp"
#include "engine/scenes/measurements.hpp"
#include "results/h5file.hpp"

namespace {

using colony::api::resolve_sweep;
using colony::api::SpecError;
using nlohmann::json;

json base() {
  return {{"scene", "agents1d"},
          {"params", {{"beta", 0.7}}},
          {"numerics", {{"domain_length", 400}}},
          {"stop", {{"time", 0.4}}},
          {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.2}}}};
}

// The field path of the SpecError a spec raises (kNone if it raises none; "" is the path of
// an error about the whole spec).
const std::string kNone = "(no error)";
std::string error_path(const json& spec, colony::api::SweepLimits sl = {}) {
  try {
    resolve_sweep(spec, colony::RunLimits{}, sl);
  } catch (const SpecError& e) {
    return e.path();
  }
  return kNone;
}

TEST(Sweep, AGridIsEveryCombinationFirstAxisSlowestSeedsInnermost) {
  const auto s = resolve_sweep({{"base", base()},
                                {"axes", {{{"field", "params.E"}, {"values", {1e6, 4e6}}},
                                          {{"field", "params.beta"}, {"values", {0.5, 0.7, 0.9}}}}},
                                {"seeds", 2}});
  ASSERT_EQ(s.children.size(), 12u);
  EXPECT_EQ(s.points, 6);
  EXPECT_EQ(s.children[0].axes, json({{"params.E", 1e6}, {"params.beta", 0.5}}));
  EXPECT_EQ(s.children[0].seed, 1);
  EXPECT_EQ(s.children[1].seed, 2);
  EXPECT_EQ(s.children[2].axes, json({{"params.E", 1e6}, {"params.beta", 0.7}}));
  EXPECT_EQ(s.children[11].axes, json({{"params.E", 4e6}, {"params.beta", 0.9}}));
  // Each child is a whole resolved run spec with the axis values and its seed in it.
  EXPECT_EQ(s.children[11].spec.resolved["params"]["E"], 4e6);
  EXPECT_EQ(s.children[11].spec.resolved["params"]["beta"], 0.9);
  EXPECT_EQ(s.children[11].spec.resolved["seed"], 2);
  EXPECT_EQ(s.children[11].spec.given["numerics"]["domain_length"], 400);
  EXPECT_EQ(s.resolved["runs"], 12);
}

TEST(Sweep, ZipPairsTheAxesAndRangesSpaceTheirValues) {
  const auto z = resolve_sweep({{"base", base()},
                                {"combine", "zip"},
                                {"axes", json::array({json{{"field", "params.E"}, {"range", {{"from", 1e6}, {"to", 1.6e7}, {"count", 5}, {"spacing", "log"}}}},
                                                      json{{"field", "params.phi"}, {"range", {{"from", 5}, {"to", 25}, {"count", 5}}}}})},
                                {"first_seed", 7}});
  ASSERT_EQ(z.children.size(), 5u);
  const double E[] = {1e6, 2e6, 4e6, 8e6, 1.6e7}, phi[] = {5, 10, 15, 20, 25};
  for (int i = 0; i < 5; ++i) {
    // Log spacing rounded to 12 digits: 4e6 exactly, not 3999999.9999999986.
    EXPECT_EQ(z.children[static_cast<std::size_t>(i)].axes["params.E"].get<double>(), E[i]) << i;
    EXPECT_EQ(z.children[static_cast<std::size_t>(i)].axes["params.phi"].get<double>(), phi[i]) << i;
    EXPECT_EQ(z.children[static_cast<std::size_t>(i)].seed, 7);
  }
  // An integer field gets integers.
  const auto n = resolve_sweep({{"base", {{"scene", "strip2d"}, {"stop", {{"time", 0.1}}}}},
                                {"axes", {{{"field", "params.width"}, {"range", {{"from", 20}, {"to", 40}, {"count", 3}}}}}}});
  EXPECT_EQ(n.children[1].spec.resolved["params"]["width"], 30);
}

TEST(Sweep, EveryBadFieldIsNamedBeforeAnythingRuns) {
  const json ok = {{"base", base()}, {"axes", {{{"field", "params.E"}, {"values", {1e6}}}}}};
  EXPECT_EQ(error_path(ok), kNone);
  auto with = [&](const std::string& key, const json& v) {
    json s = ok;
    s[key] = v;
    return s;
  };
  EXPECT_EQ(error_path(json::array()), "");  // not an object: the whole spec (path "")
  EXPECT_EQ(error_path({{"axes", json::array()}}), "base");
  EXPECT_EQ(error_path(with("bogus", 1)), "bogus");
  EXPECT_EQ(error_path(with("seeds", 0)), "seeds");
  EXPECT_EQ(error_path(with("seeds", 1.5)), "seeds");
  EXPECT_EQ(error_path(with("combine", "cartesian")), "combine");
  EXPECT_EQ(error_path(with("combine", 1)), "combine");  // a wrong type is a 400, never a 500
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}, {"range", {{"from", 1}, {"to", 2}, {"count", 3}, {"spacing", true}}}}})),
            "axes[0].range.spacing");
  EXPECT_EQ(error_path(with("axes", {{{"field", 7}, {"values", {1}}}})), "axes[0].field");
  EXPECT_EQ(error_path(with("window", {{"from", "0.5"}})), "window.from");
  EXPECT_EQ(error_path(with("observables", {"front_speed", "colour"})), "observables[1]");
  EXPECT_EQ(error_path(with("observables", {"front_speed", "front_speed"})), "observables[1]");
  EXPECT_EQ(error_path(with("window", {{"from", 0.8}, {"to", 0.5}})), "window.to");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.nonsense"}, {"values", {1}}}})), "axes[0].field");
  EXPECT_EQ(error_path(with("axes", {{{"field", "seed"}, {"values", {1}}}})), "axes[0].field");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}}})), "axes[0]");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}, {"values", json::array()}}})), "axes[0].values");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}, {"range", {{"from", 1}, {"to", 2}, {"count", 1}}}}})), "axes[0].range.count");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}, {"range", {{"from", -1}, {"to", 2}, {"count", 3}, {"spacing", "log"}}}}})),
            "axes[0].range");
  EXPECT_EQ(error_path(with("axes", {{{"field", "params.E"}, {"values", {1e6}}}, {{"field", "params.E"}, {"values", {2e6}}}})),
            "axes[1].field");
  json zip = with("combine", "zip");  // zip of unequal axes
  zip["axes"] = {{{"field", "params.E"}, {"values", {1e6, 2e6}}}, {{"field", "params.phi"}, {"values", {5}}}};
  EXPECT_EQ(error_path(zip), "axes[1]");
  // A base that is not a valid spec names base.*; a child that is not names the child.
  json b = ok;
  b["base"]["params"]["E"] = -1;
  EXPECT_EQ(error_path(b), "base.params.E");
  json big_seed = ok;
  big_seed["base"]["seed"] = 9007199254740990.0;  // a valid run seed, but no room for the seeds after it
  EXPECT_EQ(error_path(big_seed), "base.seed");
  json child = with("axes", {{{"field", "params.E"}, {"values", {1e6, -5}}}});
  child["seeds"] = 3;
  EXPECT_EQ(error_path(child), "children[3].params.E");  // point 1, seed 1: run 3
  try {
    resolve_sweep(child);
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("params.E = -5"), std::string::npos) << e.what();
  }
}

TEST(Sweep, TheNumberOfRunsIsBounded) {
  const json s = {{"base", base()}, {"axes", {{{"field", "params.E"}, {"range", {{"from", 1e6}, {"to", 2e6}, {"count", 30}}}}}}, {"seeds", 10}};
  colony::api::SweepLimits sl;
  sl.max_children = 299;
  EXPECT_EQ(error_path(s, sl), "axes");
  sl.max_children = 300;
  EXPECT_EQ(error_path(s, sl), kNone);
  // A grid whose size overflows is refused, not wrapped around.
  json big = {{"base", base()}, {"axes", json::array()}};
  for (const char* f : {"params.E", "params.phi", "params.beta", "params.D", "params.zeta", "params.c0"}) {
    json values = json::array();
    for (int i = 0; i < 1000; ++i) values.push_back(1.0 + i);
    big["axes"].push_back({{"field", f}, {"values", values}});
  }
  EXPECT_EQ(error_path(big), "axes");
}

TEST(Sweep, TheSummaryMatchesTheSeriesInTheFilesAndTheSpreadOverSeeds) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("colony-sweep-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto s = resolve_sweep({{"base", base()}, {"axes", {{{"field", "params.E"}, {"values", {1e6, 4e6}}}}}, {"seeds", 2},
                                {"window", {{"from", 0.5}, {"to", 1.0}}}});
  std::vector<colony::api::ChildState> st;
  for (const auto& c : s.children) {
    const std::string out = (dir / (std::to_string(c.index) + ".h5")).string();
    const auto o = colony::api::run_to_file(c.spec, out, nullptr, 1);
    ASSERT_EQ(o.status, colony::RunStatus::Successful);
    st.push_back({"successful", out, ""});
  }
  st[3].status = "failed";  // a failed run is reported, and left out of its point's mean
  const json sum = colony::api::sweep_summary(s, st);
  ASSERT_EQ(sum["runs"].size(), 4u);
  // Run 0's front speed: the least-squares slope over the second half of its run, recomputed.
  const colony::results::H5File f(st[0].result_file);
  const auto t = f.series_time("front_position"), x = f.series("front_position");
  std::vector<double> tt, xx;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= 0.5 * t.back() - 1e-12 && t[i] <= t.back() + 1e-12) { tt.push_back(t[i]); xx.push_back(x[i]); }
  const auto fit = colony::fit_line(tt, xx);
  const json& v0 = sum["runs"][0]["observables"]["front_speed"];
  EXPECT_DOUBLE_EQ(v0["value"].get<double>(), fit.slope);
  EXPECT_DOUBLE_EQ(v0["error"].get<double>(), fit.slope_error);
  EXPECT_GT(fit.slope, 100);
  EXPECT_EQ(sum["runs"][0]["observables"]["final_cells"]["value"], static_cast<std::int64_t>(f.series("cells").back()));
  // Point 0: mean and standard error of its two seeds.
  const double a = sum["runs"][0]["observables"]["front_speed"]["value"], b = sum["runs"][1]["observables"]["front_speed"]["value"];
  const json& p0 = sum["points"][0]["observables"]["front_speed"];
  EXPECT_DOUBLE_EQ(p0["mean"].get<double>(), (a + b) / 2);
  EXPECT_NEAR(p0["se"].get<double>(), std::fabs(a - b) / 2, 1e-12 * std::fabs(a));
  EXPECT_EQ(p0["n"], 2);
  // Point 1: run 3 failed, so one seed: a mean and no standard error.
  const json& p1 = sum["points"][1]["observables"]["front_speed"];
  EXPECT_EQ(p1["n"], 1);
  EXPECT_TRUE(p1["se"].is_null());
  EXPECT_EQ(sum["points"][1]["successful"], 1);
  EXPECT_EQ(sum["counts"]["failed"], 1);
  // CSV: a header and one row per run (per point), the axis as a column.
  const std::string csv = colony::api::summary_csv(sum), agg = colony::api::aggregate_csv(sum);
  EXPECT_EQ(csv.rfind("index,params.E,seed,status,front_speed,front_speed_error,", 0), 0u) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  EXPECT_NE(csv.find("\r\n3,4000000,2,failed,"), std::string::npos) << csv;
  EXPECT_EQ(std::count(agg.begin(), agg.end(), '\n'), 3);
  fs::remove_all(dir);
}

}  // namespace
