// bench_snapshot: on a saved colony (the last snapshot of a run's HDF5 file, frozen flags
// included), the neighbour-list rebuild (Simulation::rebuild_neighbours: bin order, reorder,
// build) phase by phase, then the contact passes rkc2 makes (a full pass with marking the near
// pairs, forces-only passes on the near pairs and on the whole list), so that a 1e6-cell radial
// colony (12% of it mobile) can be timed in seconds instead of a 40-minute growth run. Each
// rebuild round starts from the state the round before left (the order is then already the bin
// order, as it nearly is between a run's builds). The contact passes see the cells as saved,
// at rest: the pairs and the work are a run's, the forces not its moving state.
//
//   bench_snapshot FILE.h5 [--repeats 10] [--pass-repeats R] [--near-skin 0.2] [--threads 2]
//
// --pass-repeats: rounds of the contact passes (default: --repeats); many, with --repeats 1, to
// profile the passes alone.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/peak_memory.hpp"
#include "engine/core/support.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/mechanics/neighbour_list.hpp"
#include "results/h5file.hpp"

namespace {

struct Args {
  std::string file;
  int repeats = 10, threads = 2, pass_repeats = 0;  // 0: as repeats
  double near_skin = 0.2;                            // d, as Simulation sets it for rkc2
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr, "bench_snapshot: %s\nusage: bench_snapshot FILE.h5 [--repeats 10] [--pass-repeats R] [--near-skin 0.2] [--threads 2]\n", why.c_str());
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> int {
      if (i + 1 >= argc) usage(k + " needs a value");
      const int v = std::atoi(argv[++i]);
      if (v < 1) usage(k + " must be a positive integer");
      return v;
    };
    if (k == "--repeats") a.repeats = value();
    else if (k == "--threads") a.threads = value();
    else if (k == "--pass-repeats") a.pass_repeats = value();
    else if (k == "--near-skin") {
      if (i + 1 >= argc) usage(k + " needs a value");
      a.near_skin = std::atof(argv[++i]);
      if (!(a.near_skin > 0)) usage(k + " must be a positive number (in diameters)");
    }
    else if (!k.empty() && k[0] == '-') usage("unknown option " + k);
    else a.file = k;
  }
  if (a.file.empty()) usage("no file given");
  if (a.pass_repeats == 0) a.pass_repeats = a.repeats;
  return a;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  omp_set_num_threads(a.threads);
  colony::Cells c;
  double diameter = 1, skin = 1, period = 0, l_max = 0, noise = 0, E = 0, blend = 0;
  try {
    const colony::results::H5File f(a.file);
    const nlohmann::json spec = nlohmann::json::parse(f.string_dataset("/parameters/resolved_spec"));
    diameter = spec.at("params").value("diameter", 1.0);  // the unit of length, not in every spec
    skin = spec.at("numerics").at("skin").get<double>();
    l_max = spec.at("params").at("aspect_ratio").get<double>() * diameter;
    noise = spec.at("params").at("division_noise").get<double>();
    E = spec.at("params").at("E").get<double>();
    blend = spec.at("params").at("parallel_blend_sine").get<double>();
    if (spec.at("scene") == "strip2d") period = spec.at("params").at("width").get<double>();
    const std::size_t last = f.dims("/particles/cells/position/value").at(0) - 1;
    const auto pos = f.frame("/particles/cells/position/value", last);
    const auto dir = f.frame("/particles/cells/orientation/value", last);
    const auto len = f.frame("/particles/cells/length/value", last);
    const auto frozen = f.frame("/particles/cells/frozen/value", last);
    const auto id = f.frame("/particles/cells/id/value", last);
    for (std::size_t k = 0; k < len.size(); ++k) {
      if (!(len[k] > 0)) continue;  // padding of a shorter frame
      c.add(pos[2 * k], pos[2 * k + 1], dir[2 * k], dir[2 * k + 1], len[k], colony::rod_area(len[k], diameter),
            l_max, static_cast<std::int64_t>(id[k]));
      c.frozen.back() = frozen[k] != 0 ? 1 : 0;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_snapshot: %s: %s\n", a.file.c_str(), e.what());
    return 2;
  }
  std::size_t mobile = 0;
  for (auto v : c.frozen) mobile += v == 0;
  std::printf("%s: %zu cells, %zu mobile, skin %.3g um, %d threads\n", a.file.c_str(), c.size(), mobile, skin, a.threads);

  colony::NeighbourList list;
  std::vector<double> t_order, t_reorder, t_build;
  std::vector<std::uint8_t> keep;
  std::vector<std::uint32_t> perm, key, count;
  colony::Cells::ReorderScratch scratch;  // kept between rounds, as Simulation keeps it
  for (int r = 0; r <= a.repeats; ++r) {
    const double t0 = colony::wall_seconds();
    keep.assign(c.size(), 1);
    double longest = l_max * (1 + noise);
    for (double l : c.length) longest = std::max(longest, l);
    const double bin = longest + skin;
    colony::spatial_order(c, period, bin, keep, perm, key, count);
    const double t1 = colony::wall_seconds();
    c.reorder(perm, scratch);
    const double t2 = colony::wall_seconds();
    list.build(c, period, diameter, skin, bin, 0.0);
    const double t3 = colony::wall_seconds();
    if (r == 0) continue;  // the first round puts the cells in bin order
    t_order.push_back(t1 - t0); t_reorder.push_back(t2 - t1); t_build.push_back(t3 - t2);
  }
  std::printf("median of %d rounds (ms): bin order %.2f, reorder %.2f, build %.2f, total %.2f; %zu pairs\n",
              a.repeats, 1e3 * median(t_order), 1e3 * median(t_reorder), 1e3 * median(t_build),
              1e3 * (median(t_order) + median(t_reorder) + median(t_build)), list.pairs());

  // The contact passes, on the list just built, in rkc2's configuration (near_skin 0.2 d unless --near-skin says).
  colony::HertzContacts hc;
  hc.near_skin = a.near_skin * diameter;
  hc.parallel_blend_sin2 = blend * blend;
  const colony::Wall wall{};
  std::vector<double> t_full, t_near, t_all;
  for (int r = 0; r <= a.pass_repeats; ++r) {
    hc.forces_only = false;
    const double t0 = colony::wall_seconds();
    hc.compute(c, list, period, E, diameter, wall);
    const double t1 = colony::wall_seconds();
    hc.forces_only = true;
    hc.compute(c, list, period, E, diameter, wall);  // gathers the near pairs
    const double t2 = colony::wall_seconds();
    hc.compute(c, list, period, E, diameter, wall);
    const double t3 = colony::wall_seconds();
    // The whole list, forces only: with near_skin 0 the pass cannot use the near pairs.
    hc.near_skin = 0;
    hc.compute(c, list, period, E, diameter, wall);
    const double t4 = colony::wall_seconds();
    hc.near_skin = a.near_skin * diameter;
    if (r == 0) continue;
    t_full.push_back(t1 - t0); t_near.push_back(t3 - t2); t_all.push_back(t4 - t3);
  }
  std::printf("contact passes, median (ms): full with marking %.2f, near pairs %.2f (%zu pairs), whole list forces-only %.2f\n",
              1e3 * median(t_full), 1e3 * median(t_near), hc.near_pairs(), 1e3 * median(t_all));
  std::printf("peak RSS %.0f MiB\n", colony::bench::peak_rss_mib());
  return 0;
}
