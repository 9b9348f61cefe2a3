// bench_contacts: the cost of one contact-force pass, by kind, on a grown strip2d colony with its
// frozen backing: the full pass (forces, stiffness, overlaps: the start and end of every rkc2
// step), the forces-only pass over the whole neighbour list, and the forces-only pass over the
// near pairs only (rkc2's inner stages), for a few near_skin values, and the full pass that also
// marks the near pairs (as a run's full passes do). The kinds alternate
// `--rounds` times in one process (this machine is shared and noisy: compare within a round).
//
//   bench_contacts [--width 200] [--time 1.2] [--seed 1] [--threads 2] [--rounds 3] [--passes 300]
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "api/run_spec.hpp"
#include "bench/peak_memory.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/core/support.hpp"

namespace {

using colony::HertzContacts;

struct Args {
  double width = 200, time = 1.2;
  int seed = 1, threads = 2, rounds = 3, passes = 300;
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const double v = std::atof(argv[i + 1]);
    if (k == "--width") a.width = v;
    else if (k == "--time") a.time = v;
    else if (k == "--seed") a.seed = static_cast<int>(v);
    else if (k == "--threads") a.threads = static_cast<int>(v);
    else if (k == "--rounds") a.rounds = static_cast<int>(v);
    else if (k == "--passes") a.passes = static_cast<int>(v);
    else {
      std::fprintf(stderr, "bench_contacts: unknown option %s\n", k.c_str());
      std::exit(2);
    }
  }
  if (argc % 2 == 0) {
    std::fprintf(stderr, "usage: bench_contacts [--width W] [--time T] [--seed S] [--threads N] [--rounds R] [--passes P]\n");
    std::exit(2);
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  omp_set_num_threads(a.threads);
  const nlohmann::json spec = {{"scene", "strip2d"},
                               {"seed", a.seed},
                               {"params", {{"width", a.width}}},
                               {"stop", {{"time", a.time + 1}, {"cells", 100000000}}}};
  colony::Simulation sim(colony::api::resolve_spec(spec).config);
  const double t0 = colony::wall_seconds();
  if (!sim.advance_to(a.time)) {
    std::fprintf(stderr, "bench_contacts: growing the colony failed: %s\n", sim.message().c_str());
    return 1;
  }
  const colony::Cells& c = sim.cells();
  const colony::NeighbourList& list = sim.neighbour_list();
  const colony::PhysicsParams& p = sim.config().physics;
  std::size_t frozen = 0;
  for (auto f : c.frozen) frozen += f;
  HertzContacts probe = sim.contacts();
  probe.forces_only = false;
  probe.compute(c, list, sim.scene().period_x(), p.E, p.diameter, sim.scene().wall());
  const colony::ContactStats st = probe.overlap_stats();
  std::printf("strip2d W = %g um at t = %g h (grown in %.1f s, %d threads): %zu cells, %zu frozen, %zu listed pairs "
              "(skin %g um), %lld touching, mean overlap %.3f d\n",
              a.width, a.time, colony::wall_seconds() - t0, a.threads, c.size(), frozen, list.pairs(), list.skin(),
              static_cast<long long>(st.contacts), st.mean_overlap());
  auto per_pass = [&](HertzContacts& h, bool light) {
    h.forces_only = light;
    const double s = colony::wall_seconds();
    double sink = 0;
    for (int r = 0; r < a.passes; ++r)
      sink += h.compute(c, list, sim.scene().period_x(), p.E, p.diameter, sim.scene().wall()).max_overlap;
    const double ms = (colony::wall_seconds() - s) / a.passes * 1e3;
    return sink >= 0 ? ms : -ms;
  };
  std::printf("round | full pass (ms) | forces-only, whole list (ms) | forces-only, near pairs: near_skin (um) -> ms [pairs] "
              "| full pass marking the near pairs at 0.4 d (ms; a run's full passes do)\n");
  for (int round = 0; round < a.rounds; ++round) {
    HertzContacts whole = sim.contacts();
    whole.near_skin = 0;
    per_pass(whole, false);
    const double full = per_pass(whole, false);
    const double all = per_pass(whole, true);
    std::printf("%d | %.3f | %.3f (%.2f ns per listed pair) |", round, full, all, all * 1e6 / list.pairs());
    double marking = 0;
    for (const double skin : {0.2, 0.4}) {
      HertzContacts near = sim.contacts();
      near.near_skin = skin * p.diameter;
      marking = per_pass(near, false);  // full passes that mark the near pairs at this pose
      const double ms = per_pass(near, true);
      std::printf(" %.1f -> %.3f [%zu, %.0f%%]", skin * p.diameter, ms, near.near_pairs(),
                  100.0 * static_cast<double>(near.near_pairs()) / static_cast<double>(list.pairs()));
    }
    std::printf(" | %.3f\n", marking);
  }
  std::printf("peak RSS %.0f MiB\n", colony::bench::peak_rss_mib());
  return 0;
}
