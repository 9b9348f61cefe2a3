// colonyd end to end, over real HTTP on 127.0.0.1: each test starts its own daemon on a free
// port with its own data dir.
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "daemon.hpp"
#include "tests/support/h5_compare.hpp"

namespace colony::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string download(const Daemon& d, const std::string& id, const std::string& to) {
  auto r = d.get("/jobs/" + id + "/results/result.h5");
  EXPECT_TRUE(r);
  if (!r) return "";
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/x-hdf5");
  EXPECT_EQ(r->get_header_value("Accept-Ranges"), "bytes");
  EXPECT_EQ(std::stoull(r->get_header_value("Content-Length")), r->body.size());
  std::ofstream(to, std::ios::binary) << r->body;
  return r->body;
}

std::string run_cli(const json& spec, const std::string& out) {
  const std::string spec_path = out + ".json";
  std::ofstream(spec_path) << spec.dump();
  const std::string cmd = std::string(COLONY_CLI_PATH) + " run " + spec_path + " -o " + out + " --threads 1 --quiet 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return out;
}

TEST(Colonyd, SubmitPollDownloadOpen) {
  Daemon d({"--workers", "1"});
  // The landing page, conformance and processes first: what a client reads before submitting.
  const json landing = d.get_json("/");
  EXPECT_TRUE(landing.contains("links"));
  const json conf = d.get_json("/conformance");
  EXPECT_NE(conf.dump().find("ogcapi-processes-1/1.0/conf/job-list"), std::string::npos);
  const json procs = d.get_json("/processes");
  std::set<std::string> ids;
  for (const auto& p : procs["processes"]) ids.insert(p["id"].get<std::string>());
  EXPECT_TRUE(ids.count("strip2d") && ids.count("radial2d"));
  const json desc = d.get_json("/processes/strip2d");
  EXPECT_TRUE(desc["inputs"].contains("params"));
  EXPECT_EQ(desc["jobControlOptions"], json({"async-execute", "dismiss"}));

  // Submit the bare run spec (as `curl -d @examples/strip2d.json` does) and check Location.
  const json spec = short_strip_spec(5);
  auto r = d.post_json("/processes/strip2d/execution", spec.dump());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  const json created = json::parse(r->body);
  const std::string id = created["jobID"];
  // Absolute (OWSLib follows only those), at the address the client used.
  const std::string base = "http://127.0.0.1:" + std::to_string(d.port());
  EXPECT_EQ(r->get_header_value("Location"), base + "/jobs/" + id);
  EXPECT_EQ(created["status"], "accepted");
  EXPECT_EQ(id.size(), 32u);

  const json fin = d.wait_final(id);
  ASSERT_EQ(fin["status"], "successful") << fin.dump();
  EXPECT_EQ(fin["progress"], 100);
  EXPECT_TRUE(fin.contains("started") && fin.contains("finished"));
  EXPECT_GT(fin["metrics"]["cells"].get<int>(), 20);
  const json res = d.get_json("/jobs/" + id + "/results");
  EXPECT_EQ(res["result.h5"]["href"], base + "/jobs/" + id + "/results/result.h5");
  // Behind a reverse proxy: its forwarded scheme, host and prefix.
  {
    auto p = d.get("/jobs/" + id, {{"X-Forwarded-Proto", "https"}, {"X-Forwarded-Host", "colony.example.org"},
                                   {"X-Forwarded-Prefix", "/sim/"}});
    ASSERT_TRUE(p);
    EXPECT_EQ(json::parse(p->body)["links"][0]["href"], "https://colony.example.org/sim/jobs/" + id);
    auto f = d.get("/jobs/" + id, {{"Forwarded", "for=1.2.3.4;proto=https;host=\"colony.example.org:8443\""}});
    ASSERT_TRUE(f);
    EXPECT_EQ(json::parse(f->body)["links"][0]["href"], "https://colony.example.org:8443/jobs/" + id);
    auto bad = d.get("/jobs/" + id, {{"X-Forwarded-Host", "evil.org/\"><script>"}});
    ASSERT_TRUE(bad);
    EXPECT_EQ(json::parse(bad->body)["links"][0]["href"], base + "/jobs/" + id);
  }

  const std::string path = d.data_dir() + "/../dl-" + id + ".h5";
  const std::string body = download(d, id, path);
  EXPECT_EQ(read_root_attr(path, "status"), "successful");
  EXPECT_GT(dataset_dims(path, "/observables/cells/value").at(0), 10u);
  // The service adds nothing to the physics: the same spec through the CLI gives the same file.
  const std::string cli = run_cli(spec, d.data_dir() + "/../cli-" + id + ".h5");
  EXPECT_EQ(compare_h5(path, cli), "");

  // Ranges: a slice, a suffix, and one past the end.
  auto part = d.get("/jobs/" + id + "/results/result.h5", {{"Range", "bytes=100-199"}});
  ASSERT_TRUE(part);
  EXPECT_EQ(part->status, 206);
  EXPECT_EQ(part->body, body.substr(100, 100));
  auto tail = d.get("/jobs/" + id + "/results/result.h5", {{"Range", "bytes=-10"}});
  ASSERT_TRUE(tail);
  EXPECT_EQ(tail->status, 206);
  EXPECT_EQ(tail->body, body.substr(body.size() - 10));
  auto past = d.get("/jobs/" + id + "/results/result.h5", {{"Range", "bytes=" + std::to_string(body.size()) + "-"}});
  ASSERT_TRUE(past);
  EXPECT_EQ(past->status, 416);
  EXPECT_EQ(past->get_header_value("Content-Range"), "bytes */" + std::to_string(body.size()));
  // An end past the last byte is clamped to it (RFC 9110), not promised and then cut short.
  auto over = d.get("/jobs/" + id + "/results/result.h5", {{"Range", "bytes=10-999999999"}});
  ASSERT_TRUE(over);
  EXPECT_EQ(over->status, 206);
  EXPECT_EQ(over->body, body.substr(10));

  // Job list with filters.
  const json list = d.get_json("/jobs?status=successful&processID=strip2d");
  ASSERT_EQ(list["jobs"].size(), 1u);
  EXPECT_EQ(list["jobs"][0]["jobID"], id);
  EXPECT_EQ(d.get_json("/jobs?status=running")["jobs"].size(), 0u);
  fs::remove(path);
  fs::remove(cli);

  // One log line per request and per job transition.
  const std::string log = d.log();
  EXPECT_NE(log.find("POST /processes/strip2d/execution 201"), std::string::npos) << log;
  EXPECT_NE(log.find("accepted -> running"), std::string::npos);
  EXPECT_NE(log.find("running -> successful"), std::string::npos);
}

TEST(Colonyd, EveryRungOfTheLadderIsAProcessAndRunsThroughTheService) {
  Daemon d({"--workers", "2"});
  const json procs = d.get_json("/processes");
  std::set<std::string> ids;
  for (const auto& p : procs["processes"]) ids.insert(p["id"].get<std::string>());
  for (const char* s : {"strip2d", "radial2d", "vertical2d", "agents1d", "continuum1d-incompressible", "continuum1d-compressible"})
    EXPECT_TRUE(ids.count(s)) << s;
  // The incompressible model has no mechanics: its description offers no E.
  EXPECT_FALSE(d.get_json("/processes/continuum1d-incompressible")["inputs"]["params"]["schema"]["properties"].contains("E"));
  const std::string a = d.submit("continuum1d-compressible", json{{"params", {{"beta", 0.6}}}, {"numerics", {{"domain_length", 400}}},
                                                                  {"stop", {{"time", 0.3}}}});
  const std::string b = d.submit("agents1d", json{{"params", {{"beta", 0.6}}}, {"numerics", {{"domain_length", 400}}}, {"stop", {{"time", 0.3}}}});
  for (const std::string& id : {a, b}) {
    const json fin = d.wait_final(id);
    ASSERT_EQ(fin["status"], "successful") << fin.dump();
    EXPECT_GT(fin["metrics"]["front_position"].get<double>(), 30);
    const std::string path = d.data_dir() + "/../dl-" + id + ".h5";
    download(d, id, path);
    EXPECT_GT(dataset_dims(path, "/fields/c/value").at(0), 1u);
    EXPECT_GT(dataset_dims(path, "/fields/rho/value").at(1), 100u);
  }
  EXPECT_EQ(d.post_json("/processes/continuum1d-incompressible/execution", json{{"params", {{"E", 1}}}}.dump())->status, 400);
}

TEST(Colonyd, EventStreamDeliversProgressAndMetricsInOrderAndEnds) {
  Daemon d({"--workers", "1", "--heartbeat-seconds", "0.2"});
  json spec = long_strip_spec(0.45);
  const std::string id = d.submit("strip2d", spec);
  int comments = 0;
  const auto events = read_events(d, "/jobs/" + id + "/events", 120, &comments);
  ASSERT_GE(events.size(), 3u);
  EXPECT_EQ(events.front().type, "status");
  EXPECT_EQ(events.back().type, "status");
  EXPECT_EQ(json::parse(events.back().data)["status"], "successful");
  long expect_n = 1, progress = 0;
  double last_t = -1;
  for (const auto& e : events) {
    if (e.type == "metrics") {
      // Numbered 1, 2, 3, ... with no gap, simulated time increasing.
      EXPECT_EQ(std::stol(e.id), expect_n++);
      const double t = json::parse(e.data)["time"];
      EXPECT_GT(t, last_t);
      last_t = t;
    } else if (e.type == "progress") {
      ++progress;
    }
  }
  EXPECT_GE(progress, 1);
  EXPECT_GE(comments, 1) << "no heartbeat in a stream of a multi-second job";
  // The stream carried every sample the result file holds.
  const std::string path = d.data_dir() + "/../ev-" + id + ".h5";
  download(d, id, path);
  EXPECT_EQ(static_cast<long>(dataset_dims(path, "/observables/cells/value").at(0)), expect_n - 1);
  fs::remove(path);

  // A late subscriber gets the whole history, then the final status, then the end.
  const auto late = read_events(d, "/jobs/" + id + "/events", 30);
  long metrics = 0;
  for (const auto& e : late) metrics += e.type == "metrics";
  EXPECT_EQ(metrics, expect_n - 1);
  EXPECT_EQ(late.back().type, "status");
  // Last-Event-ID resumes after a sample.
  const auto resumed = read_events(d, "/jobs/" + id + "/events", 30, nullptr, nullptr, {{"Last-Event-ID", "5"}});
  ASSERT_FALSE(resumed.empty());
  EXPECT_EQ(resumed.front().type, "metrics");
  EXPECT_EQ(resumed.front().id, "6");
}

TEST(Colonyd, CancelStopsARunningJobKeepsThePartialResultAndFreesTheWorker) {
  Daemon d({"--workers", "1"});
  const std::string id = d.submit("strip2d", long_strip_spec(5.0));  // minutes if left alone
  d.wait_for(id, [](const json& s) { return s["status"] == "running" && s.contains("metrics"); });
  const double t0 = now_s();
  auto r = d.del("/jobs/" + id);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json after = d.wait_final(id, 30);
  EXPECT_LT(now_s() - t0, 10.0);
  EXPECT_EQ(after["status"], "dismissed") << after.dump();
  const std::string path = d.data_dir() + "/../cancel-" + id + ".h5";
  download(d, id, path);
  EXPECT_EQ(read_root_attr(path, "status"), "cancelled");
  fs::remove(path);
  // The worker is free: a new job runs.
  const std::string next = d.submit("strip2d", short_strip_spec(2));
  EXPECT_EQ(d.wait_final(next)["status"], "successful");
  // Dismissing a finished job removes its results.
  ASSERT_EQ(d.del("/jobs/" + next)->status, 200);
  EXPECT_EQ(d.get_json("/jobs/" + next)["status"], "dismissed");
  EXPECT_EQ(d.get("/jobs/" + next + "/results/result.h5")->status, 404);
  // A queued job is dismissed at once.
  const std::string busy = d.submit("strip2d", long_strip_spec(5.0));
  const std::string queued = d.submit("strip2d", short_strip_spec(3));
  auto q = d.del("/jobs/" + queued);
  ASSERT_TRUE(q);
  EXPECT_EQ(json::parse(q->body)["status"], "dismissed");
  d.del("/jobs/" + busy);
}

void expect_problem(const httplib::Result& r, int status, const std::string& field = "", const std::string& type_has = "") {
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << r->body;
  const json p = json::parse(r->body);
  EXPECT_EQ(p["status"], status);
  EXPECT_TRUE(p.contains("type") && p.contains("title") && p.contains("detail"));
  if (!field.empty()) {
    EXPECT_EQ(p.value("field", ""), field) << r->body;
  }
  if (!type_has.empty()) {
    EXPECT_NE(p["type"].get<std::string>().find(type_has), std::string::npos) << r->body;
  }
}

TEST(Colonyd, BadInputIsAClearErrorAndNothingIsQueued) {
  Daemon d({"--workers", "1", "--max-body-bytes", "65536"});
  const std::string ex = "/processes/strip2d/execution";
  expect_problem(d.post_json(ex, "{\"inputs\": {"), 400, "", "malformed-json");
  expect_problem(d.post_json(ex, "[1, 2]"), 400);
  expect_problem(d.post_json(ex, R"({"inputs": {"params": {"E": "stiff"}}})"), 400, "inputs.params.E", "invalid-parameter");
  expect_problem(d.post_json(ex, R"({"inputs": {"params": {"Young": 1}}})"), 400, "inputs.params.Young");
  expect_problem(d.post_json(ex, R"({"inputs": {"params": {"E": -5}}})"), 400, "inputs.params.E");
  expect_problem(d.post_json(ex, R"({"inputs": {"seed": 1.5}})"), 400, "inputs.seed");
  expect_problem(d.post_json(ex, R"({"params": {"phi": 1e9}})"), 400, "params.phi");
  expect_problem(d.post_json(ex, R"({"inputs": {"scene": "radial2d"}})"), 400, "inputs.scene");
  expect_problem(d.post_json(ex, R"({"inputs": {}, "mode": "sync"})"), 400, "mode");
  expect_problem(d.post_json("/processes/agents3d/execution", "{}"), 404, "", "no-such-process");
  expect_problem(d.get("/processes/agents3d"), 404, "", "no-such-process");
  expect_problem(d.client()->Post(ex, "seed=1", "application/x-www-form-urlencoded"), 415);
  expect_problem(d.post_json(ex, "{\"inputs\": {\"seed\": 1, \"pad\": \"" + std::string(100000, 'x') + "\"}}"), 413);
  expect_problem(d.get("/jobs/0123456789abcdef0123456789abcdef"), 404, "", "no-such-job");
  expect_problem(d.get("/jobs/nope"), 404, "", "no-such-job");
  expect_problem(d.del("/jobs/0123456789abcdef0123456789abcdef"), 404, "", "no-such-job");
  expect_problem(d.get("/jobs?status=finished"), 400, "status");
  expect_problem(d.get("/jobs?limit=0"), 400, "limit");
  expect_problem(d.get("/jobs?colour=red"), 400, "colour");
  expect_problem(d.get("/no/such/route"), 404);
  // Bytes that are not UTF-8 in the path end up in the problem's detail: still an answer.
  expect_problem(d.get("/%FF%FE"), 404);
  expect_problem(d.get("/jobs/%FF"), 404);
  EXPECT_EQ(d.get("/health")->status, 200) << "the daemon did not survive a non-UTF-8 path";
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 0u) << "a bad request queued a job";

  // Results of an unfinished job: 404 result-not-ready (the OGC exception type).
  const std::string id = d.submit("strip2d", long_strip_spec(5.0));
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  expect_problem(d.get("/jobs/" + id + "/results"), 404, "", "result-not-ready");
  expect_problem(d.get("/jobs/" + id + "/results/result.h5"), 404, "", "result-not-ready");
  d.del("/jobs/" + id);
}

TEST(Colonyd, FullQueueAnswers429) {
  Daemon d({"--workers", "1", "--max-queued", "2"});
  const std::string running = d.submit("strip2d", long_strip_spec(5.0));
  d.wait_for(running, [](const json& s) { return s["status"] == "running"; });
  const std::string a = d.submit("strip2d", short_strip_spec(1));
  const std::string b = d.submit("strip2d", short_strip_spec(2));
  auto r = d.post_json("/processes/strip2d/execution", short_strip_spec(3).dump());
  expect_problem(r, 429);
  EXPECT_FALSE(r->get_header_value("Retry-After").empty());
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 3u);
  d.del("/jobs/" + a);
  d.del("/jobs/" + b);
  d.del("/jobs/" + running);
}

TEST(Colonyd, TokenRequiredWhenSet) {
  Daemon d({"--workers", "1", "--token", "s3cret-token"});
  EXPECT_EQ(d.get("/health")->status, 200);
  auto none = d.get("/jobs");
  expect_problem(none, 401);
  EXPECT_FALSE(none->get_header_value("WWW-Authenticate").empty());
  expect_problem(d.get("/jobs", {{"Authorization", "Bearer wrong"}}), 401);
  expect_problem(d.get("/api"), 401);
  expect_problem(d.post_json("/processes/strip2d/execution", short_strip_spec().dump()), 401);
  expect_problem(d.get("/jobs/0123456789abcdef0123456789abcdef/events"), 401);
  EXPECT_EQ(d.get("/jobs", {{"Authorization", "Bearer s3cret-token"}})->status, 200);
  EXPECT_EQ(d.get("/jobs?access_token=s3cret-token")->status, 200);
  EXPECT_EQ(d.get_json("/jobs?access_token=s3cret-token")["jobs"].size(), 0u);
  // A browser: the first visit carries ?access_token=, the answer sets a cookie, and the
  // page's assets and event streams pass with that cookie alone.
  auto page = d.get("/?access_token=s3cret-token", {{"Accept", "text/html"}});
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  const std::string set_cookie = page->get_header_value("Set-Cookie");
  EXPECT_EQ(set_cookie.rfind("colonyd_token=s3cret-token;", 0), 0u) << set_cookie;
  EXPECT_NE(set_cookie.find("HttpOnly"), std::string::npos);
  EXPECT_EQ(d.get("/web/app.js", {{"Cookie", "colonyd_token=s3cret-token"}})->status, 200);
  EXPECT_EQ(d.get("/web/app.js")->status, 401);
  EXPECT_EQ(d.get("/web/app.js", {{"Cookie", "other=1; colonyd_token=nope"}})->status, 401);
  EXPECT_EQ(d.log().find("s3cret-token"), std::string::npos) << "the token was written to the log";
}

TEST(Colonyd, KillDashNineDuringARunLosesNothing) {
  const json a_spec = short_strip_spec(11), b_spec = long_strip_spec(0.6), c_spec = short_strip_spec(12);
  std::string data, a, b, c, a_bytes;
  {
    Daemon d({"--workers", "1"});
    data = d.data_dir();
    a = d.submit("strip2d", a_spec);
    ASSERT_EQ(d.wait_final(a)["status"], "successful");
    a_bytes = d.get("/jobs/" + a + "/results/result.h5")->body;
    b = d.submit("strip2d", b_spec);
    c = d.submit("strip2d", c_spec);
    d.wait_for(b, [](const json& s) { return s["status"] == "running" && s.contains("metrics"); });
    d.kill9();
    // Restart on the same data dir (the Daemon object keeps its dir: start again).
    d.start();
    const json bs = d.wait_final(b, 180), cs = d.wait_final(c, 180);
    EXPECT_EQ(bs["status"], "successful") << bs.dump();
    EXPECT_EQ(cs["status"], "successful") << cs.dump();
    EXPECT_EQ(bs["attempts"], 2);
    EXPECT_NE(d.log().find("running -> accepted (re-queued: the daemon stopped while it ran)"), std::string::npos);
    // Finished results are still there, byte for byte.
    EXPECT_EQ(d.get("/jobs/" + a + "/results/result.h5")->body, a_bytes);
    // The re-run job's result is the one an uninterrupted run gives.
    const std::string path = data + "/../k9-" + b + ".h5";
    download(d, b, path);
    const std::string cli = run_cli(b_spec, data + "/../k9cli-" + b + ".h5");
    EXPECT_EQ(compare_h5(path, cli), "");
    fs::remove(path);
    fs::remove(cli);
    // No temporary file survives under the job folders.
    for (const auto& dir : fs::directory_iterator(data + "/jobs"))
      for (const auto& f : fs::directory_iterator(dir.path()))
        EXPECT_TRUE(f.path().filename() == "result.h5" || f.path().filename() == "result.xmf") << f.path();
  }
}

TEST(Colonyd, SigtermDrainsAndRequeuesWhatDidNotFinish) {
  Daemon d({"--workers", "1", "--drain-seconds", "1.5"});
  const std::string id = d.submit("strip2d", long_strip_spec(0.6));
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  const double t0 = now_s();
  std::atomic<bool> saw_503{false};
  std::thread probe([&] {
    // While draining: submissions answer 503, /health still answers.
    for (int k = 0; k < 100 && !saw_503; ++k) {
      auto r = d.post_json("/processes/strip2d/execution", short_strip_spec().dump());
      if (r && r->status == 503) saw_503 = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  // An event stream open on the running job ends when the daemon stops.
  std::atomic<bool> stream_ended{false};
  std::thread stream([&] {
    read_events(d, "/jobs/" + id + "/events", 120);
    stream_ended = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const int rc = d.terminate(60);
  probe.join();
  stream.join();
  EXPECT_TRUE(stream_ended.load());
  EXPECT_EQ(rc, 0);
  EXPECT_LT(now_s() - t0, 20.0);
  EXPECT_TRUE(saw_503.load());
  d.start();
  const json s = d.wait_final(id, 180);
  EXPECT_EQ(s["status"], "successful") << s.dump();
  // The probe's submissions before the drain (if any) were accepted and run; none was lost.
  const json all = d.get_json("/jobs");
  for (const auto& j : all["jobs"])
    EXPECT_EQ(d.wait_final(j["jobID"], 120)["status"], "successful");
}

TEST(Colonyd, SigtermLetsRunningJobsFinishAndASecondSignalStopsThemNow) {
  // Default drain: a running job finishes before the daemon exits.
  Daemon d({"--workers", "1"});
  const std::string id = d.submit("strip2d", long_strip_spec(0.45));
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  ASSERT_EQ(::kill(d.pid(), SIGTERM), 0);
  d.wait_exit(60);
  d.start();
  EXPECT_EQ(d.get_json("/jobs/" + id)["status"], "successful") << "the drain did not let the job finish";
  EXPECT_EQ(d.get_json("/jobs/" + id)["attempts"], 1);
  // A second signal while draining: the long job is stopped at once and re-queued.
  const std::string longer = d.submit("strip2d", long_strip_spec(5.0));
  d.wait_for(longer, [](const json& s) { return s["status"] == "running"; });
  const double t0 = now_s();
  ::kill(d.pid(), SIGTERM);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(d.pid(), SIGTERM);
  d.wait_exit(60);
  EXPECT_LT(now_s() - t0, 20.0);
  d.start();
  const json s = d.get_json("/jobs/" + longer);
  EXPECT_TRUE(s["status"] == "accepted" || s["status"] == "running") << s.dump();
  d.del("/jobs/" + longer);
}

TEST(Colonyd, FiftySubmissionsAndTwentyStreamsWhileHealthStaysResponsive) {
  Daemon d({"--workers", "2", "--heartbeat-seconds", "0.5"});
  std::vector<std::string> ids(50);
  {
    std::vector<std::thread> ts;
    for (int k = 0; k < 50; ++k)
      ts.emplace_back([&, k] {
        json spec = short_strip_spec(100 + k);
        spec["stop"]["time"] = 0.1;
        ids[k] = d.submit("strip2d", spec);
      });
    for (auto& t : ts) t.join();
  }
  std::set<std::string> unique(ids.begin(), ids.end());
  EXPECT_EQ(unique.size(), 50u);
  EXPECT_EQ(unique.count(""), 0u);
  // 20 streams on the last jobs (queued for a while), opened at once.
  std::atomic<int> ended_ok{0};
  std::vector<std::thread> streams;
  for (int k = 30; k < 50; ++k)
    streams.emplace_back([&, k] {
      const auto ev = read_events(d, "/jobs/" + ids[k] + "/events", 180);
      if (!ev.empty() && ev.back().type == "status" && json::parse(ev.back().data)["status"] == "successful") ++ended_ok;
    });
  double worst = 0;
  for (int k = 0; k < 40; ++k) {
    const double t = now_s();
    auto r = d.get("/health");
    worst = std::max(worst, now_s() - t);
    EXPECT_TRUE(r && r->status == 200);
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  EXPECT_LT(worst, 2.0) << "/health took " << worst << " s with 20 streams open";
  for (auto& t : streams) t.join();
  EXPECT_EQ(ended_ok.load(), 20);
  for (const auto& id : ids) {
    if (!id.empty()) {
      EXPECT_EQ(d.wait_final(id)["status"], "successful");
    }
  }
  // Submission order is run order with one... two workers: job k starts no later than job k+2.
  const json m = d.get_json("/jobs?limit=100");
  EXPECT_EQ(m["jobs"].size(), 50u);
  auto metrics = d.get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("colonyd_jobs{status=\"successful\"} 50"), std::string::npos) << metrics->body;
  EXPECT_NE(metrics->body.find("colonyd_http_requests_total{code=\"201\"} 50"), std::string::npos) << metrics->body;
  EXPECT_NE(metrics->body.find("colonyd_queue_length 0"), std::string::npos);
  EXPECT_NE(metrics->body.find("colonyd_cell_steps_total"), std::string::npos);
}

TEST(Colonyd, EventStreamsAreCapped) {
  Daemon d({"--workers", "1", "--max-streams", "2", "--heartbeat-seconds", "0.2"});
  const std::string id = d.submit("strip2d", long_strip_spec(5.0));
  std::atomic<bool> stop{false};
  std::vector<std::thread> ts;
  for (int k = 0; k < 2; ++k)
    ts.emplace_back([&] { read_events(d, "/jobs/" + id + "/events", 60, nullptr, [&](const SseEvent&) { return !stop; }); });
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  const double until = now_s() + 10;
  while (now_s() < until) {
    auto h = d.get_json("/health");
    if (h["event_streams"] == 2) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  expect_problem(d.get("/jobs/" + id + "/events"), 503);
  EXPECT_EQ(d.get("/health")->status, 200);
  stop = true;
  for (auto& t : ts) t.join();
  d.del("/jobs/" + id);
}

TEST(Colonyd, PathTraversalNeverLeavesTheJobFolder) {
  Daemon d({"--workers", "1"});
  const std::string id = d.submit("strip2d", short_strip_spec(4));
  ASSERT_EQ(d.wait_final(id)["status"], "successful");
  const std::string base = "/jobs/" + id + "/results/";
  const std::vector<std::string> attempts = {base + "..%2F..%2Fjobs.sqlite", base + "../../jobs.sqlite", base + "%2e%2e%2f%2e%2e%2fjobs.sqlite",
                              base + "..", base + "result.h5%00.txt", base + "result.h5/../../../jobs.sqlite",
                              "/jobs/..%2F" + id + "/results/result.h5", "/jobs/" + id + "%2F..%2F..%2Fjobs.sqlite",
                              "/web/..%2F..%2F..%2Fetc%2Fpasswd", "/web/../../etc/passwd", "/web/%2e%2e/CMakeLists.txt",
                              "/jobs/" + id + "/results/jobs.sqlite"};
  for (const std::string& p : attempts) {
    auto r = d.get(p);
    ASSERT_TRUE(r) << p;
    EXPECT_EQ(r->status, 404) << p << " -> " << r->body.substr(0, 200);
    EXPECT_EQ(r->body.find("SQLite format"), std::string::npos) << p;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << p;
  }
  // A result replaced by a symlink (to a file outside) is not followed.
  const std::string f = d.data_dir() + "/jobs/" + id + "/result.h5";
  fs::remove(f);
  fs::create_symlink("/etc/passwd", f);
  EXPECT_EQ(d.get(base + "result.h5")->status, 404);
  // Nor is a job folder replaced by a symlink.
  fs::remove(f);
  fs::rename(d.data_dir() + "/jobs/" + id, d.data_dir() + "/moved");
  fs::create_directory_symlink(d.data_dir() + "/moved", d.data_dir() + "/jobs/" + id);
  EXPECT_EQ(d.get(base + "result.h5")->status, 404);
}

// Every operation of /api exists and answers with a code the document lists for it.
TEST(Colonyd, OpenApiDocumentMatchesTheServer) {
  Daemon d({"--workers", "1"});
  const std::string id = d.submit("strip2d", short_strip_spec(6));
  ASSERT_EQ(d.wait_final(id)["status"], "successful");
  auto r = d.get("/api");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const json doc = json::parse(r->body);
  EXPECT_EQ(doc["openapi"].get<std::string>().substr(0, 2), "3.");
  std::set<std::string> op_ids;
  int checked = 0;
  for (const auto& [path, item] : doc["paths"].items()) {
    for (const auto& [method, op] : item.items()) {
      EXPECT_TRUE(op_ids.insert(op["operationId"].get<std::string>()).second) << "duplicate operationId";
      std::string url = path;
      auto sub = [&](const std::string& name, const std::string& value) {
        const auto p = url.find("{" + name + "}");
        if (p != std::string::npos) url.replace(p, name.size() + 2, value);
      };
      sub("processID", "strip2d");
      sub("jobID", id);
      sub("resultName", "result.h5");
      sub("asset", "app.js");
      sub("frame", "0.png");
      ASSERT_EQ(url.find('{'), std::string::npos) << "undocumented path parameter in " << path;
      if (method == "delete") continue;  // checked below, last
      auto res = method == "get" ? d.get(url) : d.post_json(url, short_strip_spec(7).dump());
      ASSERT_TRUE(res) << method << " " << url;
      EXPECT_TRUE(op["responses"].contains(std::to_string(res->status)))
          << method << " " << url << " answered " << res->status << ", not in the document";
      ++checked;
    }
  }
  EXPECT_GE(checked, 14);
  auto del = d.del("/jobs/" + id);
  EXPECT_TRUE(doc["paths"]["/jobs/{jobID}"]["delete"]["responses"].contains(std::to_string(del->status)));
  // A route the document does not list does not exist.
  EXPECT_EQ(d.get("/jobs/" + id + "/logs")->status, 404);
  EXPECT_FALSE(doc["paths"].contains("/jobs/{jobID}/logs"));
  // The documented run-spec schema is the one api/ enforces.
  EXPECT_TRUE(doc["components"]["schemas"]["runSpec"]["properties"].contains("params"));
}

TEST(Colonyd, ReadinessAndLandingPage) {
  Daemon d({"--workers", "1"});
  EXPECT_EQ(d.get_json("/ready")["status"], "ready");
  auto html = d.get("/", {{"Accept", "text/html,application/xhtml+xml"}});
  ASSERT_TRUE(html);
  EXPECT_EQ(html->status, 200);
  EXPECT_NE(html->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(html->body.find("<table id=\"jobs\""), std::string::npos);
  auto js = d.get("/web/app.js");
  ASSERT_TRUE(js);
  EXPECT_EQ(js->status, 200);
  EXPECT_NE(js->get_header_value("Content-Type").find("javascript"), std::string::npos);
  EXPECT_EQ(d.get("/", {{"Accept", "application/json"}})->get_header_value("Content-Type"), "application/json");
}

}  // namespace
}  // namespace colony::test
