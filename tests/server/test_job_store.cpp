// The job store and the event hub on their own (no HTTP).
#include <unistd.h>

#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "server/event_hub.hpp"
#include "server/job_store.hpp"

namespace colony::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct TempDb {
  std::string dir;
  TempDb() {
    char t[] = "/tmp/colony-store-XXXXXX";
    dir = mkdtemp(t);
  }
  ~TempDb() { fs::remove_all(dir); }
  std::string path() const { return dir + "/jobs.sqlite"; }
};

// A sweep's status follows its runs; a job another executor holds is not claimed again; a
// dismissed job stays dismissed whatever an executor reports late.
TEST(JobStore, SweepStatusFollowsItsRunsAndHandedOnJobsAreNotClaimedTwice) {
  TempDb t;
  JobStore s(t.path());
  const std::vector<NewChild> kids(3, NewChild{"strip2d", json::object(), json::object()});
  const JobRecord sw = s.insert_sweep(json::object(), {{"runs", 3}}, kids, 100);
  EXPECT_EQ(sw.status, kAccepted);
  auto runs = s.sweep_children(sw.id);
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[2].sweep_index, 2);
  EXPECT_THROW(s.insert_sweep(json::object(), json::object(), std::vector<NewChild>(98, kids[0]), 100), QueueFull);
  // Handed to an executor: stays accepted, held, not claimed by anyone else.
  const auto a = s.claim_next("slurm:");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->id, runs[0].id);
  EXPECT_EQ(s.get(a->id)->status, kAccepted);
  EXPECT_EQ(s.get(a->id)->executor_ref, "slurm:");
  EXPECT_EQ(s.get(sw.id)->status, kAccepted);
  const auto b = s.claim_next();
  ASSERT_TRUE(b);
  EXPECT_EQ(b->id, runs[1].id) << "a held job was claimed again";
  EXPECT_EQ(s.get(sw.id)->status, kRunning);
  s.set_external(a->id, "slurm:17", kRunning, "running in Slurm job 17");
  EXPECT_EQ(s.handed_on("slurm:").size(), 1u);
  s.finish(a->id, kSuccessful, "done");
  s.finish(b->id, kFailed, "unstable");
  // The last run is dismissed while queued; an executor's late report does not revive it.
  s.dismiss(runs[2].id);
  s.set_external(runs[2].id, "slurm:18", kRunning, "late");
  s.finish(runs[2].id, kSuccessful, "late");
  EXPECT_EQ(s.get(runs[2].id)->status, kDismissed);
  const auto fin = s.get(sw.id);
  EXPECT_EQ(fin->status, kSuccessful) << fin->message;  // a failed run does not fail the sweep
  EXPECT_NE(fin->message.find("1 successful, 1 failed, 1 dismissed"), std::string::npos) << fin->message;
  EXPECT_DOUBLE_EQ(fin->progress, 100.0);
  EXPECT_FALSE(s.claim_next()) << "a sweep's own job is never claimed";
  // A queued job whose cancel was asked while an executor held it is dismissed, not run.
  const JobRecord j = s.insert("strip2d", json::object(), json::object(), 100);
  ASSERT_TRUE(s.claim_next("slurm:"));
  s.set_external(j.id, "slurm:19", kRunning, "running");
  s.dismiss(j.id);  // running: cancel requested
  EXPECT_FALSE(s.requeue_lost(j.id, "its Slurm job is gone"));
  EXPECT_EQ(s.get(j.id)->status, kDismissed);
}

TEST(JobStore, ClaimsInSubmissionOrderAndSurvivesReopening) {
  TempDb t;
  std::vector<std::string> ids;
  {
    JobStore s(t.path());
    for (int k = 0; k < 5; ++k) ids.push_back(s.insert("strip2d", json{{"seed", k}}, json{{"seed", k}}, 100).id);
    EXPECT_EQ(s.claim_next()->id, ids[0]);
  }
  JobStore s(t.path());  // a new process opening the same file
  EXPECT_EQ(s.get(ids[0])->status, kRunning);
  EXPECT_EQ(s.get(ids[0])->attempts, 1);
  for (int k = 1; k < 5; ++k) {
    auto r = s.claim_next();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->id, ids[k]);
    EXPECT_EQ(r->spec_given["seed"], k);
  }
  EXPECT_FALSE(s.claim_next());
  EXPECT_NE(ids[0], ids[1]);
  EXPECT_EQ(ids[0].size(), 32u);
}

TEST(JobStore, QueueLimitCountsOnlyWaitingJobs) {
  TempDb t;
  JobStore s(t.path());
  s.insert("strip2d", json::object(), json::object(), 2);
  s.insert("strip2d", json::object(), json::object(), 2);
  EXPECT_THROW(s.insert("strip2d", json::object(), json::object(), 2), QueueFull);
  s.claim_next();
  EXPECT_NO_THROW(s.insert("strip2d", json::object(), json::object(), 2));
}

TEST(JobStore, RecoveryRequeuesInterruptedJobsAndHonoursCancels) {
  TempDb t;
  std::string a, b, c;
  {
    JobStore s(t.path());
    a = s.insert("strip2d", json::object(), json::object(), 10).id;
    b = s.insert("strip2d", json::object(), json::object(), 10).id;
    c = s.insert("strip2d", json::object(), json::object(), 10).id;
    s.claim_next();
    s.append_metrics(a, {json{{"time", 0.1}}, json{{"time", 0.2}}});
    s.set_progress(a, 40, json{{"fraction", 0.4}});
    s.claim_next();
    s.dismiss(b);  // running: a cancel is asked, the daemon dies before it takes effect
    s.claim_next();
    s.finish(c, kSuccessful, "done");
  }
  JobStore s(t.path());
  const auto requeued = s.recover_interrupted();
  ASSERT_EQ(requeued, std::vector<std::string>{a});
  const auto ra = s.get(a);
  EXPECT_EQ(ra->status, kAccepted);
  EXPECT_EQ(ra->progress, 0);
  EXPECT_TRUE(ra->metrics.is_null());
  EXPECT_TRUE(s.metrics_since(a, 0, 100).empty()) << "a re-run starts its metrics from 1 again";
  EXPECT_EQ(s.get(b)->status, kDismissed);
  EXPECT_EQ(s.get(c)->status, kSuccessful);
  EXPECT_EQ(s.claim_next()->id, a);
}

TEST(JobStore, MetricsAreNumberedAndTheNewestAreKept) {
  TempDb t;
  JobStore s(t.path());
  const auto id = s.insert("strip2d", json::object(), json::object(), 10).id;
  s.claim_next();
  for (int k = 0; k < 3; ++k) s.append_metrics(id, {json{{"k", 2 * k}}, json{{"k", 2 * k + 1}}});
  const auto all = s.metrics_since(id, 0, 100);
  ASSERT_EQ(all.size(), 6u);
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(all[k].first, k + 1);
    EXPECT_EQ(all[k].second["k"], k);
  }
  const auto tail = s.metrics_since(id, 2, 2);
  ASSERT_EQ(tail.size(), 2u);
  EXPECT_EQ(tail[0].first, 5);
  EXPECT_EQ(s.get(id)->metrics["k"], 5);
}

TEST(JobStore, ListFiltersAndPages) {
  TempDb t;
  JobStore s(t.path());
  for (int k = 0; k < 5; ++k) s.insert(k % 2 ? "radial2d" : "strip2d", json::object(), json::object(), 10);
  JobFilter f;
  f.process = {"strip2d"};
  EXPECT_EQ(s.list(f).size(), 3u);
  f = {};
  f.limit = 2;
  const auto page1 = s.list(f);
  ASSERT_EQ(page1.size(), 2u);
  EXPECT_GT(page1[0].seq, page1[1].seq);  // newest first
  f.before_seq = page1[1].seq;
  EXPECT_EQ(s.list(f).size(), 2u);
  f = {};
  f.status = {kAccepted, kRunning};
  EXPECT_EQ(s.list(f).size(), 5u);
}

TEST(EventHub, SubscriberSeesEventsInOrderAndTheEnd) {
  EventHub hub;
  EventHub::Subscription sub(hub, "job");
  std::thread pub([&] {
    for (int k = 1; k <= 100; ++k) hub.publish("job", "metrics", json{{"k", k}}, k);
    hub.close("job", json{{"status", "successful"}});
  });
  std::vector<Event> got;
  bool ended = false;
  while (!ended) {
    auto ev = sub.wait(std::chrono::milliseconds(1000), ended);
    got.insert(got.end(), ev.begin(), ev.end());
  }
  pub.join();
  ASSERT_EQ(got.size(), 101u);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(got[k].metrics_n, k + 1);
  EXPECT_EQ(got.back().type, "status");
}

TEST(EventHub, ShutdownEndsWaitingSubscribers) {
  EventHub hub;
  EventHub::Subscription sub(hub, "job");
  std::thread t([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    hub.shutdown();
  });
  bool ended = false;
  const auto start = std::chrono::steady_clock::now();
  sub.wait(std::chrono::seconds(30), ended);
  t.join();
  EXPECT_TRUE(ended);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
}

}  // namespace
}  // namespace colony::server
