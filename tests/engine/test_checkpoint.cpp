// A model's state, saved between two steps and loaded into a model made from the same config,
// continues exactly as the original: every cell, the nutrient field and the clocks bit for bit,
// in every 2D scene and for every integrator. A damaged state is refused, naming why.
#include <gtest/gtest.h>

#include <string>

#include "engine/agents2d/simulation.hpp"
#include "engine/core/model.hpp"
#include "engine/output/state_archive.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

void expect_same(const Simulation& a, const Simulation& b, const std::string& what) {
  ASSERT_EQ(a.cells().size(), b.cells().size()) << what;
  EXPECT_EQ(a.time(), b.time()) << what;
  EXPECT_EQ(a.steps(), b.steps()) << what;
  const Cells& p = a.cells();
  const Cells& q = b.cells();
  EXPECT_EQ(p.x, q.x) << what;
  EXPECT_EQ(p.y, q.y) << what;
  EXPECT_EQ(p.ux, q.ux) << what;
  EXPECT_EQ(p.uy, q.uy) << what;
  EXPECT_EQ(p.length, q.length) << what;
  EXPECT_EQ(p.mass, q.mass) << what;
  EXPECT_EQ(p.id, q.id) << what;
  EXPECT_EQ(p.lineage, q.lineage) << what;
  EXPECT_EQ(p.frozen, q.frozen) << what;
  EXPECT_EQ(a.nutrient().values(), b.nutrient().values()) << what;
  EXPECT_EQ(a.nutrient().y_lo(), b.nutrient().y_lo()) << what;
  EXPECT_EQ(a.biomass_total(), b.biomass_total()) << what;
}

struct Case {
  const char* scene;
  const char* integrator;
  double t_save, t_end;
};

class Resume : public ::testing::TestWithParam<Case> {};

TEST_P(Resume, ALoadedStateContinuesBitForBit) {
  const Case c = GetParam();
  nlohmann::json patch = {{"numerics", {{"integrator", c.integrator}}}, {"stop", {{"time", c.t_end}}}};
  if (std::string(c.scene) == "strip2d") patch["params"] = {{"width", 30}};
  const RunConfig cfg = test::config_for(c.scene, patch);
  Simulation a(cfg);
  while (a.time() < c.t_save) ASSERT_TRUE(a.step()) << a.message();
  StateWriter w;
  a.save_state(w);
  const std::string bytes = w.finish();
  Simulation b(cfg);
  StateReader r(bytes);
  b.load_state(r);
  expect_same(a, b, "at the checkpoint");
  // Far enough for list rebuilds, divisions, nutrient updates and (strip2d) freezing.
  int steps = 0;
  while (a.time() < c.t_end) {
    ASSERT_TRUE(a.step()) << a.message();
    ASSERT_TRUE(b.step()) << b.message();
    ++steps;
  }
  EXPECT_GT(steps, 20);
  EXPECT_GT(a.cells().size(), 20u);
  expect_same(a, b, std::string(c.scene) + " " + c.integrator + " after " + std::to_string(steps) + " steps");
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, Resume,
    ::testing::Values(Case{"strip2d", "explicit_euler", 0.05, 0.1}, Case{"strip2d", "adaptive_euler", 0.2, 0.5},
                      Case{"strip2d", "rkc1", 0.2, 0.6}, Case{"strip2d", "rkc2", 0.2, 0.6}, Case{"strip2d", "ros2", 0.2, 0.45},
                      Case{"radial2d", "rkc1", 0.5, 0.9}, Case{"radial2d", "rkc2", 0.5, 0.9},
                      Case{"radial2d", "adaptive_euler", 0.5, 0.8}, Case{"vertical2d", "adaptive_euler", 0.4, 0.7}),
    [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.scene) + "_" + i.param.integrator; });

// The 1D models: their whole state, saved after both have run on, is the same bytes.
TEST(Resume, TheOneDimensionalModelsContinueBitForBit) {
  for (const char* scene : {"agents1d", "continuum1d-incompressible", "continuum1d-compressible"}) {
    const RunConfig cfg = test::config_for(scene, {{"stop", {{"time", 1.0}}}});
    std::unique_ptr<Model> a = make_model(cfg);
    const bool agents = std::string(scene) == "agents1d";
    const double t_save = agents ? 0.3 : 0.1, t_end = agents ? 0.6 : 0.2;  // before the continuum fronts reach their grids' end
    while (a->time() < t_save) ASSERT_TRUE(a->step()) << scene << ": " << a->message();
    StateWriter w;
    a->save_state(w);
    std::unique_ptr<Model> b = make_model(cfg);
    StateReader r(w.finish());
    b->load_state(r);
    int steps = 0;
    while (a->time() < t_end) {
      ASSERT_TRUE(a->step()) << scene << ": " << a->message();
      ASSERT_TRUE(b->step()) << scene << ": " << b->message();
      ++steps;
    }
    EXPECT_GT(steps, 20) << scene;
    StateWriter wa, wb;
    a->save_state(wa);
    b->save_state(wb);
    EXPECT_TRUE(wa.finish() == wb.finish()) << scene << ": the states differ after " << steps << " steps";
    EXPECT_EQ(a->time(), b->time()) << scene;
  }
}

// A writer that streams to a sink gives the same bytes as one that keeps them, in pieces none
// larger than a section's data or the 1 MiB buffer, and a counting writer counts them exactly.
TEST(State, AStreamedStateIsTheSameBytesInBoundedPieces) {
  const std::vector<double> big(300000, 0.25);         // 2.4 MB: handed over straight
  std::vector<std::uint32_t> mid(100000);              // 400 kB: through the buffer
  for (std::size_t i = 0; i < mid.size(); ++i) mid[i] = static_cast<std::uint32_t>(i * 2654435761u);
  auto fill = [&](StateWriter& w) {
    w.put("a", 7);
    w.put("mid", mid);
    for (int k = 0; k < 5; ++k) w.put("mid", mid);  // 2 MB of small sections: the buffer flushes
    w.put("big", big);
    w.put("empty", std::vector<double>{});
    w.put("z", 2.5);
  };
  StateWriter kept;
  fill(kept);
  const std::string want = kept.finish();
  StateWriter count = StateWriter::counting();
  fill(count);
  EXPECT_EQ(count.size(), want.size());
  std::string got;
  std::size_t pieces = 0, largest = 0;
  StateWriter streamed([&](const char* d, std::size_t n) {
    got.append(d, n);
    ++pieces;
    largest = std::max(largest, n);
  });
  fill(streamed);
  EXPECT_EQ(streamed.finish(), "");
  EXPECT_TRUE(got == want) << "streamed " << got.size() << " bytes, kept " << want.size();
  EXPECT_GE(pieces, 4u);
  EXPECT_LE(largest, big.size() * sizeof(double));
  StateReader r(got);  // checks the checksum
  int a = 0;
  r.get("a", a);
  EXPECT_EQ(a, 7);
}

TEST(State, ADamagedOrForeignStateIsRefusedWithTheReason) {
  const RunConfig cfg = test::config_for("strip2d", {{"params", {{"width", 20}}}});
  Simulation a(cfg);
  while (a.time() < 0.05) ASSERT_TRUE(a.step());
  StateWriter w;
  a.save_state(w);
  const std::string good = w.finish();
  auto refuse = [&](std::string bytes, const std::string& why) {
    Simulation b(cfg);
    try {
      StateReader r(std::move(bytes));
      b.load_state(r);
      ADD_FAILURE() << "accepted a state that should say: " << why;
    } catch (const StateError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x10;
  refuse(flipped, "checksum mismatch");
  refuse(good.substr(0, good.size() / 3), "checksum mismatch");
  refuse("short", "bad magic");
  std::string other = good;
  other[0] = 'X';
  refuse(other, "bad magic");
  // A state of another scene, read by a strip2d model.
  Simulation radial(test::config_for("radial2d", nlohmann::json::object()));
  StateWriter rw;
  radial.save_state(rw);
  refuse(rw.finish(), "of another scene");
}

}  // namespace
}  // namespace colony
