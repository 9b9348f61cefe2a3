// Sweeps through the service: a bad run rejects the whole sweep before anything is queued; a
// failed run does not fail the others; the sweep's status, progress and summary follow its
// runs; DELETE of the sweep stops every run; the queue bound counts the runs.
#include <gtest/gtest.h>

#include <set>

#include "daemon.hpp"

namespace colony::test {
namespace {

using nlohmann::json;

json agents_base() {
  return {{"scene", "agents1d"},
          {"params", {{"beta", 0.7}}},
          {"numerics", {{"domain_length", 300}}},
          {"stop", {{"time", 0.3}}},
          {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.1}}}};
}

std::string submit_sweep(const Daemon& d, const json& sweep) {
  const auto r = d.post_json("/processes/sweep/execution", sweep.dump());
  EXPECT_TRUE(r && r->status == 201) << (r ? r->body : std::string("no answer"));
  return r && r->status == 201 ? json::parse(r->body)["jobID"].get<std::string>() : "";
}

TEST(Sweeps, ABadRunRejectsTheSweepNamingTheRunAndTheFieldAndNothingIsQueued) {
  Daemon d({"--workers", "1"});
  json s = {{"base", agents_base()}, {"axes", json::array({{{"field", "params.E"}, {"values", {1e6, -4e6}}}})}, {"seeds", 2}};
  auto r = d.post_json("/processes/sweep/execution", s.dump());
  ASSERT_EQ(r->status, 400) << r->body;
  const json p = json::parse(r->body);
  EXPECT_EQ(p["field"], "children[2].params.E") << p.dump();
  EXPECT_NE(p["detail"].get<std::string>().find("seed 1"), std::string::npos) << p.dump();
  // OGC form: the path is under inputs.
  r = d.post_json("/processes/sweep/execution", json({{"inputs", {{"base", agents_base()}, {"seeds", 0}}}}).dump());
  ASSERT_EQ(r->status, 400);
  EXPECT_EQ(json::parse(r->body)["field"], "inputs.seeds");
  r = d.post_json("/processes/sweep/execution", json({{"base", agents_base()}, {"axes", json::array({{{"field", "params.nope"}, {"values", {1}}}})}}).dump());
  EXPECT_EQ(json::parse(r->body)["field"], "axes[0].field");
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 0u) << "a rejected sweep queued something";
  // The bound on runs.
  Daemon small({"--workers", "1", "--max-sweep-runs", "3"});
  r = small.post_json("/processes/sweep/execution", json({{"base", agents_base()}, {"seeds", 4}}).dump());
  ASSERT_EQ(r->status, 400);
  EXPECT_EQ(json::parse(r->body)["field"], "seeds");
  // And the queue's: a sweep whose runs do not fit is refused whole.
  Daemon queue({"--workers", "1", "--max-queued", "3"});
  r = queue.post_json("/processes/sweep/execution", json({{"base", agents_base()}, {"seeds", 4}}).dump());
  EXPECT_EQ(r->status, 429) << r->body;
  EXPECT_EQ(queue.get_json("/jobs")["jobs"].size(), 0u);
}

TEST(Sweeps, AFailedRunDoesNotFailTheOthersAndTheSummaryFollowsTheRuns) {
  Daemon d({"--workers", "2"});
  json base = agents_base();
  base["numerics"]["integrator"] = "explicit_euler";
  // dt = 0.01 h is unstable for these rods: that run fails; the other succeeds.
  const std::string id = submit_sweep(d, {{"base", base}, {"axes", json::array({{{"field", "numerics.dt"}, {"values", {2e-5, 0.01}}}})}});
  ASSERT_FALSE(id.empty());
  const json fin = d.wait_final(id, 120);
  EXPECT_EQ(fin["status"], "successful") << fin.dump();
  EXPECT_NE(fin["message"].get<std::string>().find("1 successful, 1 failed"), std::string::npos) << fin["message"];
  EXPECT_EQ(fin["progress"], 100);
  ASSERT_EQ(fin["runs"].size(), 2u);
  EXPECT_EQ(fin["runs"][0]["status"], "successful");
  EXPECT_EQ(fin["runs"][1]["status"], "failed");
  // Each run is an ordinary job that names its sweep; the list filters by sweep.
  const json run = d.get_json("/jobs/" + fin["runs"][1]["jobID"].get<std::string>());
  EXPECT_EQ(run["sweep"]["jobID"], id);
  EXPECT_EQ(run["sweep"]["index"], 1);
  bool up = false;
  for (const auto& l : run["links"]) up |= l["rel"] == "up" && l["href"].get<std::string>().find("/jobs/" + id) != std::string::npos;
  EXPECT_TRUE(up) << run["links"].dump();
  EXPECT_EQ(d.get_json("/jobs?sweep=" + id)["jobs"].size(), 2u);
  EXPECT_EQ(d.get_json("/jobs?sweep=none")["jobs"].size(), 1u);
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 3u);
  EXPECT_EQ(d.get("/jobs?sweep=bogus")->status, 400);
  // The summary: a row per run, the failed one without a speed; the aggregate leaves it out.
  const auto csv = d.get("/jobs/" + id + "/results/summary.csv");
  ASSERT_EQ(csv->status, 200);
  EXPECT_NE(csv->get_header_value("Content-Type").find("text/csv"), std::string::npos);
  EXPECT_NE(csv->body.find("\r\n0,2e-05,1,successful,"), std::string::npos) << csv->body;
  EXPECT_NE(csv->body.find("\r\n1,0.01,1,failed,,"), std::string::npos) << csv->body;
  const json sum = d.get_json("/jobs/" + id + "/results/summary.json");
  EXPECT_GT(sum["runs"][0]["observables"]["front_speed"]["value"].get<double>(), 50);
  EXPECT_EQ(sum["points"][1]["observables"]["front_speed"]["n"], 0);
  const json results = d.get_json("/jobs/" + id + "/results");
  EXPECT_TRUE(results.contains("summary.csv") && results.contains("aggregate.csv") && results.contains("summary.json"));
  EXPECT_EQ(d.get("/jobs/" + id + "/results/result.h5")->status, 404);
}

TEST(Sweeps, CancellingTheSweepStopsEveryRun) {
  Daemon d({"--workers", "1"});
  const std::string id = submit_sweep(d, {{"base", long_strip_spec(5.0)}, {"seeds", 3}});
  ASSERT_FALSE(id.empty());
  const json running = d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  EXPECT_EQ(running["status"], "running");
  const auto r = d.del("/jobs/" + id);
  ASSERT_EQ(r->status, 200) << r->body;
  const json fin = d.wait_final(id, 60);
  EXPECT_EQ(fin["status"], "dismissed") << fin.dump();
  std::set<std::string> statuses;
  for (const auto& run : fin["runs"]) statuses.insert(run["status"].get<std::string>());
  EXPECT_EQ(statuses, std::set<std::string>{"dismissed"}) << fin["runs"].dump();
  // The worker is free again: an ordinary job runs.
  json quick = long_strip_spec(0.05);
  EXPECT_EQ(d.wait_final(d.submit("strip2d", quick), 60)["status"], "successful");
}

}  // namespace
}  // namespace colony::test
