// bench_growth: grows a colony with the engine's default numerics and reports, side by side in
// one run, the production step and the mechanics step (neighbour list + contacts + integrate)
// in cell-steps per second at chosen colony sizes, plus the wall time, steps and peak memory
// of the whole growth. The numbers in docs/BENCHMARKS.md come from this program.
//
//   bench_growth [--scene radial2d] [--cells 100000] [--at 10000,100000] [--window 300]
//                [--threads 2] [--spec FILE] [--save-state PREFIX]
//   bench_growth --mechanics-state FILE [--window 300] [--repeats 3] [--threads 2]
// --save-state writes each measured colony (all cells mobile) to PREFIX.<cells>; the second
// form loads one and times only the mechanics step on it, stage by stage (minutes faster than
// growing the colony again, for profiling).
#include <omp.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/run_spec.hpp"
#include "bench/peak_memory.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/core/support.hpp"

namespace {

using colony::bench::peak_rss_mib;
double wall() { return colony::wall_seconds(); }
double mechanics_seconds(const colony::StepProfile& p) { return p.neighbours + p.contacts + p.integrate; }

struct Window {
  std::size_t target;
  bool done = false;
};

// The mechanics step alone, `window` steps after one untimed step (which rebuilds the list).
struct MechanicsTiming {
  double rate;  // mobile cell-steps per second
  colony::StepProfile before, after;
};
MechanicsTiming time_mechanics(colony::Simulation& sim, int window) {
  double dt = 0;
  sim.mechanics_step(dt);
  MechanicsTiming t{0, sim.profile(), {}};
  const double m0 = wall();
  for (int k = 0; k < window; ++k) sim.mechanics_step(dt);
  const double m1 = wall();
  t.after = sim.profile();
  t.rate = (t.after.cell_steps - t.before.cell_steps) / (m1 - m0);
  return t;
}

// Colony state for --save-state / --mechanics-state: the cell arrays, raw.
void save_state(const colony::Cells& c, const std::string& path) {
  std::ofstream f(path, std::ios::binary);
  const std::uint64_t n = c.size();
  f.write(reinterpret_cast<const char*>(&n), sizeof n);
  for (const auto* v : {&c.x, &c.y, &c.ux, &c.uy, &c.length, &c.mass, &c.div_length})
    f.write(reinterpret_cast<const char*>(v->data()), static_cast<std::streamsize>(n * sizeof(double)));
  f.write(reinterpret_cast<const char*>(c.id.data()), static_cast<std::streamsize>(n * sizeof(std::int64_t)));
}

colony::Cells load_state(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::uint64_t n = 0;
  f.read(reinterpret_cast<char*>(&n), sizeof n);
  std::vector<std::vector<double>> v(7, std::vector<double>(n));
  for (auto& a : v) f.read(reinterpret_cast<char*>(a.data()), static_cast<std::streamsize>(n * sizeof(double)));
  std::vector<std::int64_t> id(n);
  f.read(reinterpret_cast<char*>(id.data()), static_cast<std::streamsize>(n * sizeof(std::int64_t)));
  if (!f) throw std::runtime_error("cannot read state " + path);
  colony::Cells c;
  for (std::uint64_t k = 0; k < n; ++k) c.add(v[0][k], v[1][k], v[2][k], v[3][k], v[4][k], v[5][k], v[6][k], id[k]);
  return c;
}

int mechanics_only(const std::string& state, int window, int repeats, double skin) {
  nlohmann::json spec = {{"scene", "radial2d"}};
  if (skin > 0) spec["numerics"] = {{"skin", skin}};
  const auto resolved = colony::api::resolve_spec(spec);
  colony::Simulation base(resolved.config);
  base.mutable_cells() = load_state(state);
  base.invalidate_neighbours();
  std::printf("# mechanics step on %s: %zu cells, all mobile, %d steps x %d repeats\n", state.c_str(),
              base.cells().size(), window, repeats);
  std::printf("# %12s %10s %10s %10s %10s %8s %10s\n", "cell_steps/s", "list_s", "contacts_s", "integr_s",
              "pairs/cell", "builds", "max_h_d");
  for (int r = 0; r < repeats; ++r) {
    colony::Simulation sim = base;
    const MechanicsTiming t = time_mechanics(sim, window);
    const colony::StepProfile &q0 = t.before, &q1 = t.after;
    std::printf("  %12.4g %10.3f %10.3f %10.3f %10.2f %8lld %10.4f\n", t.rate,
                q1.neighbours - q0.neighbours, q1.contacts - q0.contacts, q1.integrate - q0.integrate,
                static_cast<double>(sim.neighbour_list().pairs()) / sim.cells().size(),
                static_cast<long long>(q1.list_builds - q0.list_builds), sim.contact_stats().max_overlap);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene = "radial2d", spec_file;
  long long max_cells = 100000;
  std::vector<std::size_t> at = {10000, 100000};
  int window = 300, threads = 2, repeats = 3;
  std::string save_prefix, mech_state;
  double skin = 0;  // --mechanics-state only: 0 = the default
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (a == "--scene") scene = next();
    else if (a == "--cells") max_cells = std::stoll(next());
    else if (a == "--window") window = std::stoi(next());
    else if (a == "--threads") threads = std::stoi(next());
    else if (a == "--spec") spec_file = next();
    else if (a == "--no-freeze") continue;
    else if (a == "--save-state") save_prefix = next();
    else if (a == "--mechanics-state") mech_state = next();
    else if (a == "--repeats") repeats = std::stoi(next());
    else if (a == "--skin") skin = std::stod(next());
    else if (a == "--at") {
      at.clear();
      std::stringstream s(next());
      std::string x;
      while (std::getline(s, x, ',')) at.push_back(std::stoull(x));
    } else {
      std::fprintf(stderr, "unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  omp_set_num_threads(threads);
  if (!mech_state.empty()) return mechanics_only(mech_state, window, repeats, skin);
  nlohmann::json spec = {{"scene", scene}, {"stop", {{"cells", max_cells}, {"time", 1e4}}}};
  bool no_freeze = false;
  for (int i = 1; i < argc; ++i) no_freeze |= std::string(argv[i]) == "--no-freeze";
  if (no_freeze) spec["numerics"] = {{"freeze", false}};
  // It times the grown colony with every cell made mobile, and counts cells through cells():
  // the frozen interior must stay in it (no FrozenArchive).
  if (scene == "radial2d") spec["numerics"]["frozen_archive"] = false;
  if (!spec_file.empty()) {
    std::ifstream in(spec_file);
    spec = nlohmann::json::parse(in);
  }
  const auto resolved = colony::api::resolve_spec(spec);
  colony::Simulation sim(resolved.config);
  std::printf("# bench_growth scene=%s threads=%d integrator=%s default numerics\n", scene.c_str(), threads,
              colony::integrator_name(resolved.config.numerics.integrator));
  std::printf("# %8s %8s %10s %12s %14s %14s %10s %10s %8s\n", "cells", "frozen", "steps", "t_sim_h",
              "full_cs_per_s", "mech_cs_per_s", "dt_h", "max_h_d", "rss_MiB");
  const double t0 = wall();
  std::vector<Window> windows;
  for (auto n : at) windows.push_back({n});
  struct MechAll { std::size_t cells; double rate, builds, max_overlap, pairs_per_cell, contacts_per_cell, mean_overlap; };
  std::vector<MechAll> mech_all;
  bool stop = false;
  while (!stop) {
    if (!sim.step()) {
      std::printf("# run ended: %s\n", sim.message().c_str());
      return 3;
    }
    const std::size_t n = sim.cells().size();
    for (auto& w : windows) {
      if (w.done || n < w.target) continue;
      // Measure the next `window` steps of this colony.
      const colony::StepProfile p0 = sim.profile();
      const double w0 = wall();
      for (int k = 0; k < window; ++k)
        if (!sim.step()) break;
      const double w1 = wall();
      const colony::StepProfile p1 = sim.profile();
      const double cs = p1.cell_steps - p0.cell_steps;
      std::size_t frozen = 0;
      for (auto f : sim.cells().frozen) frozen += f;
      // The mechanics step alone on this colony with every cell mobile (a dense packing, as
      // in ../shared/PERFORMANCE.md): a copy, so the growth run goes on untouched.
      {
        colony::Simulation copy = sim;
        for (auto& f : copy.mutable_cells().frozen) f = 0;
        copy.invalidate_neighbours();  // pairs between formerly frozen cells are not listed
        if (!save_prefix.empty()) save_state(copy.cells(), save_prefix + "." + std::to_string(w.target));
        const MechanicsTiming t = time_mechanics(copy, window);
        const colony::ContactStats full = copy.contacts().overlap_stats();
        mech_all.push_back({copy.cells().size(), t.rate,
                            static_cast<double>(t.after.list_builds - t.before.list_builds), copy.contact_stats().max_overlap,
                            static_cast<double>(copy.neighbour_list().pairs()) / copy.cells().size(),
                            2.0 * full.contacts / copy.cells().size(), full.mean_overlap()});
      }
      std::printf("  %8zu %8zu %10lld %12.5f %14.4g %14.4g %10.3g %10.4f %8.1f\n", sim.cells().size(), frozen,
                  static_cast<long long>(sim.steps()), sim.time(), cs / (w1 - w0),
                  cs / (mechanics_seconds(p1) - mechanics_seconds(p0)), sim.last_dt(),
                  sim.contact_stats().max_overlap, peak_rss_mib());
      std::fflush(stdout);
      w.done = true;
    }
    if (static_cast<long long>(sim.cells().size()) >= max_cells) stop = true;
  }
  const double t1 = wall();
  const colony::StepProfile& p = sim.profile();
  std::printf("# grew to %zu cells: wall %.1f s, %lld steps, t = %.4f h, last dt = %.3g h, "
              "max overlap %.3f d, peak RSS %.1f MiB, %.3g cell-steps/s overall\n",
              sim.cells().size(), t1 - t0, static_cast<long long>(sim.steps()), sim.time(), sim.last_dt(),
              sim.contact_stats().max_overlap, peak_rss_mib(), p.cell_steps / (t1 - t0));
  std::printf("# stage seconds: neighbours %.2f (%lld builds, %lld exact drift checks), contacts %.2f, integrate %.2f, growth %.2f "
              "(uptake %.2f, division %.2f), nutrient %.2f\n",
              p.neighbours, static_cast<long long>(p.list_builds), static_cast<long long>(p.drift_checks), p.contacts, p.integrate, p.growth,
              p.uptake, p.division, p.nutrient);
  const colony::IntegratorKind kind = sim.config().numerics.integrator;
  if (kind == colony::IntegratorKind::Rkc2 || kind == colony::IntegratorKind::Rkc1 || kind == colony::IntegratorKind::Ros2)
    std::printf("# error-controlled steps: %lld force evaluations, %lld rkc stages, %lld CG iterations, %lld rejected, "
                "%lld redone (list drift, overlap, solve); %lld wakes\n",
                static_cast<long long>(p.force_evals), static_cast<long long>(p.stages), static_cast<long long>(p.cg_iterations),
                static_cast<long long>(p.rejected), static_cast<long long>(p.retries), static_cast<long long>(p.wakes));
  else
    std::printf("# dt set by: dt_max %lld steps, max_displacement %lld, stability %lld; %lld wakes\n",
                static_cast<long long>(p.dt_by_max), static_cast<long long>(p.dt_by_displacement),
                static_cast<long long>(p.dt_by_stability), static_cast<long long>(p.wakes));
  for (const auto& m : mech_all)
    std::printf("# mechanics step, all %zu cells mobile: %.4g cell-steps/s (%d steps, %.0f list builds; "
                "%.2f listed pairs and %.2f contacts per cell, overlap mean %.3f max %.3f d)\n",
                m.cells, m.rate, window, m.builds, m.pairs_per_cell, m.contacts_per_cell, m.mean_overlap, m.max_overlap);
  return 0;
}
