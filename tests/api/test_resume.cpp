// A run stopped between two steps and resumed from its checkpoint writes the same file, dataset
// for dataset, bit for bit (/timing aside), as the run that never stopped: every scene, every
// integrator, stopped twice, resumed on the other thread count. Checkpoints do not disturb the
// run they are taken from; a damaged checkpoint is refused with a reason, and the one before it
// (or a fresh start) gives the same file again; a checkpoint of another spec is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iterator>
#include <fstream>
#include <string>
#include <vector>

#include "api/runner.hpp"
#include "engine/core/model.hpp"
#include "engine/output/h5_writer.hpp"
#include "tests/support/h5_compare.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Suspends the run at the `at`-th poll (one per step).
class SuspendAt : public RunObserver {
 public:
  explicit SuspendAt(long at) : at_(at) {}
  bool suspend_requested() override { return ++polls_ == at_; }
  void on_checkpoint(const Checkpoint& c) override { last_step = c.step; ++checkpoints; }
  std::int64_t last_step = -1;
  int checkpoints = 0;

 private:
  long at_, polls_ = 0;
};

void remove_result(const std::string& f) {
  fs::remove(f);
  fs::remove(fs::path(f).replace_extension(".xmf"));
  fs::remove_all(ResultWriter::work_dir(f));
}

api::ResolvedSpec spec_for(const std::string& scene, const std::string& integrator) {
  json s = {{"scene", scene}, {"seed", 5}, {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.05}}}};
  if (scene == "strip2d") s["params"] = {{"width", 30}}, s["stop"] = {{"time", 0.4}};
  if (scene == "radial2d") s["stop"] = {{"time", 3}, {"cells", 150}};
  if (scene == "vertical2d") s["stop"] = {{"time", 3}, {"cells", 120}};
  if (scene == "agents1d") s["stop"] = {{"time", 1.0}}, s["numerics"] = {{"domain_length", 400}};
  if (scene.rfind("continuum1d", 0) == 0)
    s["stop"] = {{"time", 1.0}}, s["numerics"] = {{"domain_length", 400}, {"grid_spacing", 1.0}},
    s["output"]["snapshot_interval"] = 0.2;
  if (!integrator.empty()) s["numerics"]["integrator"] = integrator;
  // The fixed-step method takes ~10x the steps: a shorter run, still past several divisions.
  if (integrator == "explicit_euler")
    s["stop"]["time"] = s["stop"]["time"].get<double>() / (scene == "radial2d" || scene == "vertical2d" ? 24 : 8);
  return api::resolve_spec(s);
}

struct Case {
  std::string scene, integrator;
  int threads;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.scene << " " << c.integrator << " " << c.threads << " threads"; }

std::string name_of(const ::testing::TestParamInfo<Case>& i) {
  std::string n = i.param.scene + "_" + (i.param.integrator.empty() ? "default" : i.param.integrator) + "_" +
                  std::to_string(i.param.threads) + "threads";
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

class Resume : public ::testing::TestWithParam<Case> {};

TEST_P(Resume, StoppedTwiceAndResumedWritesTheSameFile) {
  const Case c = GetParam();
  const api::ResolvedSpec spec = spec_for(c.scene, c.integrator);
  const std::string ref = test::temp_path("ref.h5"), out = test::temp_path("resumed.h5");
  const RunOutcome r = api::run_to_file(spec, ref, nullptr, c.threads);
  ASSERT_EQ(r.status, RunStatus::Successful) << r.message;
  ASSERT_GT(r.steps, 6);
  // Stopped after a third of the steps, then after another third, on alternating thread counts.
  const long first = std::max<long>(1, r.steps / 3), second = std::max<long>(1, r.steps / 3);
  SuspendAt s1(first);
  const RunOutcome a = api::run_to_file(spec, out, &s1, c.threads);
  ASSERT_EQ(a.status, RunStatus::Suspended) << a.message;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(s1.last_step, first);
  const RunOutcome once = api::run_to_file(spec, out, nullptr, 3 - c.threads);
  ASSERT_EQ(once.status, RunStatus::Successful) << once.message;
  EXPECT_EQ(test::compare_h5(ref, out), "") << "resumed once";
  // ... and once more from the middle of a resumed run.
  fs::remove(out);
  SuspendAt s2(first);
  ASSERT_EQ(api::run_to_file(spec, out, &s2, c.threads).status, RunStatus::Suspended);
  SuspendAt s3(second);
  const RunOutcome b = api::run_to_file(spec, out, &s3, 3 - c.threads);
  ASSERT_EQ(b.status, RunStatus::Suspended) << b.message;
  EXPECT_EQ(b.attempt, 2);
  EXPECT_EQ(s3.last_step, first + second);
  std::vector<std::string> notes;
  api::FileRunOptions fo;
  fo.note = [&](const std::string& n) { notes.push_back(n); };
  const RunOutcome d = api::run_to_file(spec, out, nullptr, c.threads, fo);
  ASSERT_EQ(d.status, RunStatus::Successful) << d.message;
  EXPECT_EQ(d.attempt, 3);
  EXPECT_EQ(d.steps, r.steps);
  ASSERT_FALSE(notes.empty());
  EXPECT_NE(notes[0].find("resuming"), std::string::npos) << notes[0];
  EXPECT_EQ(test::compare_h5(ref, out), "");
  EXPECT_FALSE(fs::exists(ResultWriter::work_dir(out))) << "the work folder outlives the committed result";
  remove_result(ref);
  remove_result(out);
}

std::vector<Case> cases() {
  std::vector<Case> v;
  for (const char* scene : {"strip2d", "radial2d", "vertical2d"})
    for (const char* integ : {"explicit_euler", "adaptive_euler", "rkc2", "rkc1", "ros2"})
      for (int t : {1, 2}) v.push_back({scene, integ, t});
  for (const char* integ : {"explicit_euler", "implicit_euler"})
    for (int t : {1, 2}) v.push_back({"agents1d", integ, t});
  for (const char* scene : {"continuum1d-incompressible", "continuum1d-compressible"})
    for (int t : {1, 2}) v.push_back({scene, "", t});
  return v;
}

INSTANTIATE_TEST_SUITE_P(EveryScene, Resume, ::testing::ValuesIn(cases()), name_of);

// Stopped after every single step and resumed each time: whatever a step boundary holds (forces
// cached or not, a list just rebuilt, a division pending), the file is the uninterrupted one's,
// its final state included.
TEST(Resume, StoppedAfterEveryStepWritesTheSameFile) {
  json s = {{"scene", "strip2d"}, {"seed", 9}, {"params", {{"width", 30}}}, {"stop", {{"time", 0.3}}},
            {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.04}}}};
  const api::ResolvedSpec spec = api::resolve_spec(s);
  const std::string ref = test::temp_path("ref.h5"), out = test::temp_path("every.h5");
  const RunOutcome r = api::run_to_file(spec, ref, nullptr);
  ASSERT_EQ(r.status, RunStatus::Successful);
  int attempts = 0;
  while (!fs::exists(out) && attempts < r.steps + 5) {
    SuspendAt one(1);
    api::run_to_file(spec, out, &one, 1 + attempts % 2);
    ++attempts;
  }
  EXPECT_GE(attempts, r.steps - 1);
  EXPECT_GT(r.steps, 100);
  EXPECT_EQ(test::compare_h5(ref, out), "") << attempts << " attempts";
  remove_result(ref);
  remove_result(out);
}

// Taking checkpoints (here after every step) changes nothing in the run it is taken from.
TEST(Checkpoints, TakingThemChangesNothing) {
  for (const char* scene : {"strip2d", "radial2d"}) {
    const api::ResolvedSpec spec = spec_for(scene, "");
    const std::string a = test::temp_path("none.h5"), b = test::temp_path("every_step.h5");
    {
      const auto m = make_model(spec.config);
      ResultWriter w(a);
      RunOptions o;
      o.checkpoint_seconds = std::numeric_limits<double>::infinity();
      ASSERT_EQ(run_simulation(*m, &w, nullptr, o).checkpoints, 0);
    }
    {
      const auto m = make_model(spec.config);
      ResultWriter w(b);
      RunOptions o;
      o.checkpoint_seconds = 0;
      o.spec = api::resume_key(spec.resolved);
      const RunOutcome r = run_simulation(*m, &w, nullptr, o);
      EXPECT_EQ(r.checkpoints, r.steps - 1) << scene << ": one after every step but the last";
    }
    EXPECT_EQ(test::compare_h5(a, b), "") << scene;
    remove_result(a);
    remove_result(b);
  }
}

// A resumed run keeps no copy of the checkpoint it goes on from: the state moves into the
// model's load, and the caller is told when it may let the others go (a 1e7-cell state is ~1 GB,
// and colony run held both checkpoints of the folder for the whole resumed run).
TEST(Resume, TheCheckpointStateMovesIntoTheLoad) {
  const api::ResolvedSpec spec = spec_for("strip2d", "");
  const std::string out = test::temp_path("moved.h5");
  SuspendAt stop(20);
  ASSERT_EQ(api::run_to_file(spec, out, &stop).status, RunStatus::Suspended);
  std::vector<Checkpoint> found = ResultWriter::checkpoints(out);
  ASSERT_FALSE(found.empty());
  ASSERT_FALSE(found[0].state.empty());
  {
    const auto m = make_model(spec.config);
    ResultWriter w(out, true);
    RunOptions o;
    o.spec = api::resume_key(spec.resolved);
    o.resume = &found[0];
    bool loaded = false;
    o.loaded = [&] {
      loaded = true;
      EXPECT_TRUE(found[0].state.empty()) << "the run still holds a copy of the state it loaded";
    };
    EXPECT_EQ(run_simulation(*m, &w, nullptr, o).status, RunStatus::Successful);
    EXPECT_TRUE(loaded);
  }
  remove_result(out);
}

// Suspends strip2d twice (two checkpoints in the folder: the newest and the one before it).
std::string two_checkpoints(const api::ResolvedSpec& spec, const std::string& out, long steps) {
  SuspendAt s1(steps / 3);
  EXPECT_EQ(api::run_to_file(spec, out, &s1).status, RunStatus::Suspended);
  SuspendAt s2(steps / 3);
  EXPECT_EQ(api::run_to_file(spec, out, &s2).status, RunStatus::Suspended);
  return ResultWriter::work_dir(out) + "/checkpoint";
}

void damage(const std::string& path, bool truncate) {
  const auto size = fs::file_size(path);
  if (truncate) {
    fs::resize_file(path, size / 2);
    return;
  }
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(size / 2));
  char c = 0;
  f.read(&c, 1);
  f.seekp(static_cast<std::streamoff>(size / 2));
  c = static_cast<char>(c ^ 0x5a);
  f.write(&c, 1);
}

TEST(Checkpoints, ADamagedOneIsRefusedAndTheOneBeforeItGivesTheSameFile) {
  const api::ResolvedSpec spec = spec_for("strip2d", "");
  const std::string ref = test::temp_path("ref.h5");
  const RunOutcome r = api::run_to_file(spec, ref, nullptr);
  for (bool truncate : {true, false}) {
    const std::string out = test::temp_path(truncate ? "truncated.h5" : "flipped.h5");
    damage(two_checkpoints(spec, out, r.steps), truncate);
    std::vector<std::string> notes;
    api::FileRunOptions fo;
    fo.note = [&](const std::string& n) { notes.push_back(n); };
    const RunOutcome d = api::run_to_file(spec, out, nullptr, 0, fo);
    ASSERT_EQ(d.status, RunStatus::Successful) << d.message;
    ASSERT_GE(notes.size(), 2u);
    EXPECT_NE(notes[0].find("refused a damaged checkpoint"), std::string::npos) << notes[0];
    EXPECT_NE(notes[0].find(truncate ? "truncated" : "checksum"), std::string::npos) << notes[0];
    EXPECT_NE(notes[1].find("resuming"), std::string::npos) << notes[1];
    EXPECT_EQ(d.attempt, 2) << "resumed from the first suspension's checkpoint";
    EXPECT_EQ(test::compare_h5(ref, out), "");
    remove_result(out);
  }
  // Both damaged, and a journal cut short: refused, and the run starts over (the same file).
  const std::string out = test::temp_path("both.h5");
  const std::string newest = two_checkpoints(spec, out, r.steps);
  damage(newest, false);
  damage(newest + ".prev", true);
  std::vector<std::string> notes;
  api::FileRunOptions fo;
  fo.note = [&](const std::string& n) { notes.push_back(n); };
  EXPECT_EQ(api::run_to_file(spec, out, nullptr, 0, fo).attempt, 1);
  EXPECT_EQ(notes.size(), 3u);
  EXPECT_EQ(test::compare_h5(ref, out), "");
  remove_result(out);
  const std::string cut = test::temp_path("journal.h5");
  two_checkpoints(spec, cut, r.steps);
  fs::resize_file(ResultWriter::work_dir(cut) + "/journal", 100);
  notes.clear();
  EXPECT_EQ(api::run_to_file(spec, cut, nullptr, 0, fo).attempt, 1);
  ASSERT_GE(notes.size(), 2u);
  EXPECT_NE(notes[0].find("journal"), std::string::npos) << notes[0];
  EXPECT_EQ(test::compare_h5(ref, cut), "");
  for (const auto& f : {ref, out, cut}) remove_result(f);
}

TEST(Checkpoints, OneOfAnotherSpecIsRefusedNamingTheField) {
  const api::ResolvedSpec spec = spec_for("strip2d", "");
  const std::string out = test::temp_path("other.h5");
  SuspendAt s(5);
  ASSERT_EQ(api::run_to_file(spec, out, &s).status, RunStatus::Suspended);
  json other = spec.resolved;
  other.erase("derived");
  other["params"]["width"] = 40;
  try {
    api::run_to_file(api::resolve_spec(other), out, nullptr);
    FAIL() << "a checkpoint of another spec was resumed";
  } catch (const api::ResumeConflict& e) {
    EXPECT_NE(std::string(e.what()).find("params.width"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(ResultWriter::work_dir(out) + "/checkpoint")) << "the refused checkpoint was removed";
  // Another checkpoint interval is the same spec; --fresh starts over.
  json slower = spec.resolved;
  slower.erase("derived");
  slower["output"]["checkpoint_interval"] = 5;
  EXPECT_EQ(api::run_to_file(api::resolve_spec(slower), out, nullptr).attempt, 2);
  remove_result(out);
  SuspendAt s2(5);
  ASSERT_EQ(api::run_to_file(spec, out, &s2).status, RunStatus::Suspended);
  api::FileRunOptions fresh;
  fresh.fresh = true;
  EXPECT_EQ(api::run_to_file(api::resolve_spec(other), out, nullptr, 0, fresh).attempt, 1);
  remove_result(out);
}

std::string bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A continuation starts from the parent's last state (its first frame is the parent's last),
// names the parent, runs to the new stop, and leaves the parent's file byte for byte as it was.
TEST(Continuation, StartsWhereTheParentEndedAndLeavesItUntouched) {
  for (const char* scene : {"strip2d", "vertical2d"}) {
    const api::ResolvedSpec spec = spec_for(scene, "");
    const std::string parent = test::temp_path("parent.h5"), child = test::temp_path("child.h5");
    const RunOutcome p = api::run_to_file(spec, parent, nullptr);
    ASSERT_EQ(p.status, RunStatus::Successful);
    const std::string before = bytes_of(parent);
    const double t_end = p.time;
    // vertical2d stopped at its cell count: the new stop is a later time and more cells.
    const api::ResolvedSpec next = api::continuation_spec(parent, {{"time", 1.5 * t_end}, {"cells", 100000}});
    const RunOutcome o = api::continue_to_file(parent, "JOB", next, child, nullptr);
    ASSERT_EQ(o.status, RunStatus::Successful) << o.message;
    EXPECT_DOUBLE_EQ(o.time, 1.5 * t_end);
    EXPECT_EQ(bytes_of(parent), before) << scene << ": the parent file changed";
    const auto pt = test::read_doubles(parent, "/observables/cells/time");
    const auto ct = test::read_doubles(child, "/observables/cells/time");
    ASSERT_FALSE(ct.empty());
    EXPECT_EQ(ct.front(), pt.back());
    EXPECT_EQ(test::read_doubles(child, "/observables/biomass/value").front(),
              test::read_doubles(parent, "/observables/biomass/value").back());
    const std::string pos = "/particles/cells/length/value";
    const auto pd = test::dataset_dims(parent, pos);
    const auto pv = test::read_doubles(parent, pos), cv = test::read_doubles(child, pos);
    const std::size_t per_frame_p = pv.size() / pd[0];
    // The parent's last frame is the child's first (the child's rows are at least as wide).
    for (std::size_t i = 0; i < per_frame_p; ++i) {
      const double a = pv[(pd[0] - 1) * per_frame_p + i], b = cv[i];
      if (std::isnan(a)) continue;
      ASSERT_EQ(a, b) << scene << " value " << i;
    }
    EXPECT_EQ(test::read_root_attr(child, "status"), "successful");
    EXPECT_TRUE(test::exists(child, "/parameters/parent"));
    // Stopped part-way and resumed: the same file, its parent still named.
    const std::string again = test::temp_path("child_again.h5");
    SuspendAt s(5);
    ASSERT_EQ(api::continue_to_file(parent, "JOB", next, again, &s).status, RunStatus::Suspended);
    ASSERT_EQ(api::continue_to_file(parent, "JOB", next, again, nullptr).attempt, 2);
    EXPECT_EQ(test::compare_h5(child, again), "");
    EXPECT_TRUE(test::exists(again, "/parameters/parent"));
    remove_result(again);
    // A stop the parent has met is refused, naming the field.
    try {
      api::continuation_spec(parent, {{"time", 0.5 * t_end}});
      FAIL() << "a continuation to an earlier time was accepted";
    } catch (const api::SpecError& e) {
      EXPECT_EQ(e.path(), "stop.time");
    }
    remove_result(parent);
    remove_result(child);
  }
}

TEST(Checkpoints, TwoWritersOfOneFileAreNotAllowed) {
  const std::string out = test::temp_path("locked.h5");
  ResultWriter first(out);
  EXPECT_THROW({ ResultWriter second(out); }, std::runtime_error);
}

}  // namespace
}  // namespace colony
