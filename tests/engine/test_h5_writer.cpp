#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "engine/agents2d/simulation.hpp"
#include "engine/core/run.hpp"
#include "engine/output/h5_writer.hpp"
#include "tests/support/h5_compare.hpp"
#include "tests/support/specs.hpp"

namespace colony {
namespace {

TEST(ResultFile, RoundTripOfStateObservablesAndParameters) {
  const auto cfg = test::config_for("strip2d", {{"stop", {{"time", 0.12}}}});
  const std::string path = test::temp_path("rt.h5");
  Simulation sim(cfg);
  {
    ResultWriter w(path);
    ASSERT_EQ(run_simulation(sim, &w, nullptr).status, RunStatus::Successful);
  }
  EXPECT_EQ(test::read_root_attr(path, "status"), "successful");
  // The last frame holds the final state, in index order, x wrapped into the strip.
  const auto dims = test::dataset_dims(path, "/particles/cells/position/value");
  ASSERT_EQ(dims.size(), 3u);
  const std::size_t frames = dims[0], width = dims[1], n = sim.cells().size();
  ASSERT_GE(width, n);
  const auto pos = test::read_doubles(path, "/particles/cells/position/value");
  const auto ids = test::read_ints(path, "/particles/cells/id/value");
  const auto lineage = test::read_ints(path, "/particles/cells/lineage/value");
  const auto image = test::read_ints(path, "/particles/cells/image/value");
  const auto rate = test::read_doubles(path, "/particles/cells/growth_rate/value");
  const std::size_t base = (frames - 1) * width;
  for (std::size_t i = 0; i < n; ++i) {
    double x = sim.cells().x[i];
    const double wraps = std::floor(x / cfg.physics.width);
    x -= cfg.physics.width * wraps;
    EXPECT_DOUBLE_EQ(pos[2 * (base + i)], x);
    EXPECT_DOUBLE_EQ(pos[2 * (base + i) + 1], sim.cells().y[i]);
    EXPECT_EQ(image[2 * (base + i)], wraps);  // the unwrapped x is position + image x width
    EXPECT_EQ(image[2 * (base + i) + 1], 0);
    EXPECT_EQ(ids[base + i], sim.cells().id[i]);
    EXPECT_EQ(lineage[base + i], sim.cells().lineage[i]);
    EXPECT_GE(rate[base + i], 0.0);
    EXPECT_LE(rate[base + i], cfg.physics.phi);
  }
  // Lineages are the founders' ids: as many as the strip started with, each its own founder.
  std::set<std::int64_t> founders(lineage.begin(), lineage.begin() + static_cast<std::ptrdiff_t>(width));
  founders.erase(-1);
  for (std::int64_t f : founders) EXPECT_LT(f, static_cast<std::int64_t>(founders.size()));
  // Early frames have fewer cells: the rest is the fill value -1.
  EXPECT_EQ(ids[width - 1], -1);
  const auto t = test::read_doubles(path, "/observables/biomass/time");
  const auto m = test::read_doubles(path, "/observables/biomass/value");
  ASSERT_EQ(t.size(), m.size());
  EXPECT_DOUBLE_EQ(t.back(), sim.time());
  EXPECT_DOUBLE_EQ(m.back(), sim.biomass_total());
  for (const char* obs : {"cells", "biomass", "nutrient_consumed", "front_position", "roughness", "max_overlap", "dt", "speed"})
    EXPECT_TRUE(test::exists(path, std::string("/observables/") + obs)) << obs;
  const auto resolved = nlohmann::json::parse(test::read_string(path, "/parameters/resolved_spec"));
  EXPECT_EQ(resolved["params"]["width"], 30);
  EXPECT_TRUE(resolved["params"].contains("k"));
  EXPECT_TRUE(resolved["params"].contains("beta"));
  EXPECT_TRUE(test::exists(path, "/timing/wall_seconds"));
  // The nutrient field: one element, (frame, ny, nx), with each frame's window.
  const auto fd = test::dataset_dims(path, "/fields/nutrient/value");
  ASSERT_EQ(fd.size(), 3u);
  EXPECT_EQ(fd[0], frames);
  const auto shape = test::read_ints(path, "/fields/nutrient/shape/value");
  EXPECT_EQ(shape[2 * (frames - 1)], sim.nutrient().ny());
  EXPECT_EQ(shape[2 * (frames - 1) + 1], sim.nutrient().nx());
  EXPECT_TRUE(test::exists(path, "/h5md/modules/units"));
  // The front profile and its bins: strip bins are centred at (k + 1/2) W / bins.
  const auto cd = test::dataset_dims(path, "/observables/front_profile_coordinate/value");
  const auto coord = test::read_doubles(path, "/observables/front_profile_coordinate/value");
  ASSERT_EQ(cd.size(), 2u);
  const double bin = cfg.physics.width / static_cast<double>(static_cast<int>(cfg.physics.width / cfg.physics.diameter));
  EXPECT_NEAR(coord[(frames - 1) * cd[1]], 0.5 * bin, 1e-12);
  std::filesystem::remove(path);
}

TEST(ResultFile, NothingUnderTheFinalNameUntilCommit) {
  const std::string path = test::temp_path("atomic.h5");
  std::string tmp;
  {
    ResultWriter w(path);
    tmp = w.temporary_path();
    EXPECT_TRUE(std::filesystem::exists(tmp));
    EXPECT_FALSE(std::filesystem::exists(path));
  }  // destroyed without commit: as if the run crashed
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(tmp));
}

}  // namespace
}  // namespace colony
