// bench_numerics: what each mechanics integrator costs and what it gets right, side by side in
// one process. The charts and tables of docs/NUMERICS.md come from this program.
//
//   bench_numerics stability [--out DIR] [--threads 2]
//       the largest stable step of each method against E and against colony size, with the
//       explicit estimate 2 / lambda_est beside the measured explicit blow-up
//   bench_numerics precision [--out DIR] [--threads 2] [--blend 0.01] [--growth]
//       trajectory error against wall time on a deterministic window with a converged
//       reference (a grown strip relaxing, division off; --growth: growth on)
//   bench_numerics front [--out DIR] [--threads 2] [--seeds 3] [--width 60] [--time 1.2] [--blend 0.01]
//       strip2d front speed and roughness against wall time, with their seed-to-seed error
//       bars, per method and per freezing setting (--only TEXT: the methods whose label has TEXT)
//   bench_numerics freeze [the options of front]
//       the same measurement per freezing setting of the default method (by depth behind the
//       front, numerics.freeze_depth; by stillness only; freeze_speed; none), beside explicit
//       Euler with the default freezing and with none (docs/NUMERICS.md ran it to 3 h)
// Each writes DIR/<name>.csv and SVG charts, and prints a markdown table; --blend runs the
// study with another params.parallel_blend_sine (files suffixed _blend<value>).
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/run_spec.hpp"
#include "bench/peak_memory.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/core/support.hpp"
#include "engine/scenes/measurements.hpp"
#include "validation/chart.hpp"

namespace {

std::string fmt_g(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", x);
  return b;
}

// The contact model's default near-parallel blend (params.parallel_blend_sine): the charts
// without a "_blend" suffix are for it.
constexpr double kDefaultBlend = 0.1;

using colony::Cells;
using colony::Numerics;
using colony::Simulation;
using nlohmann::json;
using colony::validation::Chart;
using colony::validation::Series;

using colony::bench::peak_rss_mib;
double wall() { return colony::wall_seconds(); }

colony::RunConfig resolve(const json& spec) { return colony::api::resolve_spec(spec).config; }

Numerics numerics_for(const std::string& scene, const json& params, const json& numerics) {
  json spec = {{"scene", scene}, {"params", params}, {"numerics", numerics}};
  return resolve(spec).numerics;
}

// Relaxation only from `grown`: no growth or nutrient update inside the window.
std::unique_ptr<Simulation> relaxing(const Simulation& grown, Numerics n) {
  auto sim = std::make_unique<Simulation>(grown);
  n.growth_dt = n.nutrient_dt = 1e9;
  n.freeze = false;
  sim->set_numerics(n);
  return sim;
}

double lambda_estimate(const Simulation& grown) {
  auto sim = relaxing(grown, grown.config().numerics);
  double dt = 0;
  Numerics n = sim->config().numerics;
  n.integrator = colony::IntegratorKind::ExplicitEuler;
  n.dt = 1e-12;
  sim->set_numerics(n);
  sim->mechanics_step(dt);
  double lmax = 0;
  const Cells& c = sim->cells();
  const double zeta = grown.config().physics.zeta;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (!c.frozen[i]) lmax = std::max(lmax, 4 * sim->contacts().stiffness[i] / (zeta * c.length[i]));
  return lmax;
}

// Explicit Euler at fixed dt blows up within `steps` steps of relaxation.
bool explicit_blows_up(const Simulation& grown, double dt, int steps = 400) {
  Numerics n = grown.config().numerics;
  n.integrator = colony::IntegratorKind::ExplicitEuler;
  n.dt = dt;
  auto sim = relaxing(grown, n);
  return !sim->advance_to(sim->time() + steps * dt);
}

// The smallest dt (to 5%) at which explicit Euler blows up.
double explicit_limit(const Simulation& grown, double guess) {
  double lo = guess, hi = guess;
  while (explicit_blows_up(grown, lo)) lo /= 2;
  hi = 2 * lo;
  while (!explicit_blows_up(grown, hi)) { lo = hi; hi *= 2; }
  while (hi > 1.05 * lo) {
    const double mid = std::sqrt(lo * hi);
    (explicit_blows_up(grown, mid) ? hi : lo) = mid;
  }
  return hi;
}

// A stiff method held at a fixed dt (error test off): every one of `steps` steps taken at full
// size, no failure, the overlap relaxing. The skin, 20 um, keeps the list valid: rkc2's inner
// stages wander further than its end points, and with a 5 um skin a stage passed 2.5 um at
// E >= 1e7 and 100x the explicit blow-up, so the step was halved. That is a list-cost limit,
// not the method's stability, which is what this map is about.
bool stiff_holds(const Simulation& grown, const std::string& method, double dt, int steps = 5) {
  Numerics n = grown.config().numerics;
  n.integrator = method == "rkc2"   ? colony::IntegratorKind::Rkc2
                 : method == "rkc1" ? colony::IntegratorKind::Rkc1
                                    : colony::IntegratorKind::Ros2;
  if (method == "rkc1") n.rkc_damping = colony::kRkc1Damping;  // its run-spec default (the colony was grown with rkc2's)
  n.dt = n.dt_max = dt;
  n.tolerance = 1e9;
  n.skin = 20.0;
  n.cg_max_iterations = 20000;
  n.max_stages = 5000;
  auto sim = relaxing(grown, n);
  std::map<std::int64_t, std::pair<double, double>> start;
  for (std::size_t i = 0; i < sim->cells().size(); ++i) start[sim->cells().id[i]] = {sim->cells().x[i], sim->cells().y[i]};
  for (int k = 0; k < steps; ++k) {
    if (!sim->step()) {
      std::fprintf(stderr, "  %s at %.3g h: %s\n", method.c_str(), dt, sim->message().c_str());
      return false;
    }
    if (sim->last_dt() < dt * (1 - 1e-9)) {
      std::fprintf(stderr, "  %s at %.3g h: step %d shortened to %.3g h (%lld retries)\n", method.c_str(), dt, k,
                   sim->last_dt(), static_cast<long long>(sim->profile().retries));
      return false;
    }
  }
  // No cell thrown: a relaxing colony moves each cell by a fraction of a diameter per contact.
  const Cells& c = sim->cells();
  double moved = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const auto& [x0, y0] = start.at(c.id[i]);
    moved = std::max(moved, std::isfinite(c.x[i]) ? std::hypot(c.x[i] - x0, c.y[i] - y0) : HUGE_VAL);
  }
  if (!(moved < 5.0)) {
    std::fprintf(stderr, "  %s at %.3g h: a cell moved %.3g um\n", method.c_str(), dt, moved);
    return false;
  }
  return true;
}

Simulation grow_radial(double E, std::size_t cells) {
  json spec = {{"scene", "radial2d"}, {"seed", 1},
               {"params", {{"E", E}}},
               {"numerics", {{"integrator", "rkc2"}, {"tolerance", 0.02}, {"skin", 1.0}, {"freeze", false}}},
               {"stop", {{"time", 100}, {"cells", 10000000}}}};
  Simulation sim(resolve(spec));
  while (sim.cells().size() < cells)
    if (!sim.step()) throw std::runtime_error("growing the stability-map colony: " + sim.message());
  return sim;
}

void stability(const std::string& out) {
  struct Row { std::string sweep; double E; std::size_t cells; double estimate, limit, rkc2, rkc1, ros2; };
  std::vector<Row> rows;
  const std::vector<double> factors = {1, 3, 10, 30, 100, 300, 1000};
  auto largest_held = [&](const Simulation& g, const std::string& m, double limit) {
    double best = 0;
    for (double f : factors) {
      if (!stiff_holds(g, m, f * limit)) break;
      best = f * limit;
    }
    return best;
  };
  auto measure = [&](const std::string& sweep, double E, std::size_t N) {
    const Simulation g = grow_radial(E, N);
    const double est = 2 / lambda_estimate(g);
    const double lim = explicit_limit(g, 4 * est);
    Row r{sweep, E, g.cells().size(), est, lim, largest_held(g, "rkc2", lim), largest_held(g, "rkc1", lim),
          largest_held(g, "ros2", lim)};
    std::printf("| %s | %.0e | %zu | %.3g | %.3g | %.3g (%.0fx) | %.3g (%.0fx) | %.3g (%.0fx) |\n", sweep.c_str(), E, r.cells,
                est, lim, r.rkc2, r.rkc2 / lim, r.rkc1, r.rkc1 / lim, r.ros2, r.ros2 / lim);
    std::fflush(stdout);
    rows.push_back(r);
  };
  std::printf("| sweep | E (Pa) | cells | 2/lambda_est (h) | explicit blow-up (h) | rkc2 held (h) | rkc1 held (h) | ros2 held (h) |\n"
              "|---|---|---|---|---|---|---|---|\n");
  for (double E : {1e5, 1e6, 4e6, 1e7, 3e7, 1e8}) measure("E", E, 1000);
  for (std::size_t N : {100, 300, 1000, 3000}) measure("size", 4e6, N);

  std::ofstream csv(out + "/stability.csv");
  csv << "sweep,E,cells,explicit_estimate_h,explicit_blowup_h,rkc2_held_h,rkc1_held_h,ros2_held_h\n";
  for (const Row& r : rows)
    csv << r.sweep << ',' << r.E << ',' << r.cells << ',' << r.estimate << ',' << r.limit << ',' << r.rkc2 << ',' << r.rkc1 << ','
        << r.ros2 << '\n';
  for (const std::string sweep : {"E", "size"}) {
    Series est{"explicit: 2 / lambda_est", {}, {}, {}}, lim{"explicit: measured blow-up", {}, {}, {}},
        rk{"rkc2: largest step held (of 1-1000x the blow-up)", {}, {}, {}},
        r1{"rkc1: largest step held (of 1-1000x the blow-up)", {}, {}, {}}, ro{"ros2: largest step held (of 1-1000x the blow-up)", {}, {}, {}};
    est.dashed = true;
    for (const Row& r : rows) {
      if (r.sweep != sweep) continue;
      const double x = sweep == "E" ? r.E : static_cast<double>(r.cells);
      est.x.push_back(x); est.y.push_back(r.estimate);
      lim.x.push_back(x); lim.y.push_back(r.limit);
      rk.x.push_back(x); rk.y.push_back(r.rkc2);
      r1.x.push_back(x); r1.y.push_back(r.rkc1);
      ro.x.push_back(x); ro.y.push_back(r.ros2);
    }
    Chart c(sweep == "E" ? "Largest stable step against E (radial2d, 1000 cells, relaxing)"
                         : "Largest stable step against colony size (radial2d, E = 4e6 Pa, relaxing)",
            sweep == "E" ? "E (Pa)" : "cells", "dt (h)", true, true);
    c.add(est).add(lim).add(rk).add(r1).add(ro);
    c.write_svg(out + "/stability_" + sweep + ".svg");
  }
}

// ---- precision: trajectory error on a deterministic window ----

struct Method {
  std::string label, family;
  json numerics;
};

double rms_position_error(const Cells& a, const Cells& ref, double period) {
  std::map<std::int64_t, std::size_t> at;
  for (std::size_t i = 0; i < ref.size(); ++i) at[ref.id[i]] = i;
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::size_t j = at.at(a.id[i]);
    double dx = a.x[i] - ref.x[j];
    dx -= period * std::nearbyint(dx / period);  // the strip is periodic in x
    s += dx * dx + std::pow(a.y[i] - ref.y[j], 2);
  }
  return std::sqrt(s / static_cast<double>(a.size()));
}

void precision(const std::string& out, double blend, bool growth) {
  // A strip grown for 0.4 h, then a window of 0.01 h with division off, so every method
  // integrates the same set of cells (matched by id): the packing relaxing with growth off
  // (the default), or with growth on (--growth), where growth is applied between mechanics
  // steps, so a method with longer steps applies it later: the stiff methods' error then stops
  // at that splitting error (~1e-3 um, docs/NUMERICS.md).
  const json params = {{"width", 60}, {"parallel_blend_sine", blend}};
  const double period = 60;
  Simulation grown(resolve({{"scene", "strip2d"}, {"seed", 3}, {"params", params},
                            {"numerics", {{"integrator", "adaptive_euler"}}}}));
  if (!grown.advance_to(0.4)) throw std::runtime_error(grown.message());
  for (double& l : grown.mutable_cells().div_length) l = 1e9;
  const double T = 0.01;
  const double lim = explicit_limit(grown, 4 * 2 / lambda_estimate(grown));
  std::printf("grown strip: %zu cells, explicit blow-up at %.3g h\n", grown.cells().size(), lim);
  auto run = [&](const json& numerics, double& seconds, std::int64_t& evals) {
    auto sim = std::make_unique<Simulation>(grown);
    Numerics n = numerics_for("strip2d", params, numerics);
    if (!growth) n.growth_dt = n.nutrient_dt = 1e9;  // no growth update inside the window
    sim->set_numerics(n);
    const std::int64_t e0 = sim->profile().force_evals;
    const double t0 = wall();
    if (!sim->advance_to(grown.time() + T)) throw std::runtime_error(sim->message());
    seconds = wall() - t0;
    evals = sim->profile().force_evals - e0;
    return sim;
  };
  double sref, sref2;
  std::int64_t eref, eref2;
  const auto ref = run({{"integrator", "explicit_euler"}, {"dt", lim / 40}}, sref, eref);
  const auto ref2 = run({{"integrator", "explicit_euler"}, {"dt", lim / 80}}, sref2, eref2);
  const double ref_err = rms_position_error(ref2->cells(), ref->cells(), period);
  std::printf("reference: explicit Euler at blow-up / 40 (%.3g s); against blow-up / 80: %.3g um RMS\n", sref, ref_err);

  std::vector<Method> methods;
  for (double f : {0.9, 0.5, 0.25, 0.125})
    methods.push_back({"explicit_euler dt = " + std::to_string(f).substr(0, 5) + " x blow-up", "explicit_euler",
                       {{"integrator", "explicit_euler"}, {"dt", f * lim}}});
  // The reference's step with the stiff methods' default skin: the list must not change the answer.
  for (double skin : {0.5, 1.0, 3.0})
    methods.push_back({"explicit_euler dt = 0.125 x blow-up, skin " + fmt_g(skin), "explicit_euler skin " + fmt_g(skin),
                       {{"integrator", "explicit_euler"}, {"dt", 0.125 * lim}, {"skin", skin}}});
  for (double md : {0.2, 0.05, 0.0125})
    methods.push_back({"adaptive_euler max_displacement " + std::to_string(md).substr(0, 6), "adaptive_euler",
                       {{"integrator", "adaptive_euler"}, {"max_displacement", md}}});
  for (const char* m : {"rkc2", "rkc1", "ros2"})
    for (double skin : {0.3, 1.0})
      for (double tol : {1e-1, 1e-2, 1e-3, 1e-4})
        methods.push_back({std::string(m) + " skin " + std::to_string(skin).substr(0, 3) + " tol " + std::to_string(tol),
                           std::string(m) + " skin " + std::to_string(skin).substr(0, 3),
                           {{"integrator", m}, {"tolerance", tol}, {"skin", skin}, {"dt_max", T}}});
  const std::string tag = (blend == kDefaultBlend ? "" : "_blend" + fmt_g(blend)) + (growth ? "_growth" : "");
  std::ofstream csv(out + "/precision" + tag + ".csv");
  csv << "family,label,seconds,force_evaluations,rms_error_um\n";
  std::map<std::string, Series> curves;
  std::printf("| method | wall (s) | force evaluations | RMS position error (um) |\n|---|---|---|---|\n");
  for (const Method& m : methods) {
    double s;
    std::int64_t e;
    try {
      const auto sim = run(m.numerics, s, e);
      const double err = rms_position_error(sim->cells(), ref->cells(), period);
      std::printf("| %s | %.3g | %lld | %.3g |\n", m.label.c_str(), s, static_cast<long long>(e), err);
      std::fflush(stdout);
      csv << m.family << ',' << m.label << ',' << s << ',' << e << ',' << err << '\n';
      Series& c = curves[m.family];
      c.name = m.family;
      c.x.push_back(s);
      c.y.push_back(std::max(err, 1e-9));
    } catch (const std::exception& ex) {
      std::printf("| %s | failed: %s | | |\n", m.label.c_str(), ex.what());
    }
  }
  Chart c("Work-precision: grown strip (60 um), 0.01 h window, " + std::string(growth ? "growth on" : "relaxing (growth off)") +
              ", division off, parallel_blend_sine " + fmt_g(blend),
          "wall time (s)",
          "RMS position error against the reference (um)", true, true);
  for (auto& [k, s] : curves) c.add(s);
  Series floor{"reference's own error (blow-up/40 vs /80)", {sref2 / 4, sref2}, {ref_err, ref_err}, {}};
  floor.dashed = true;
  floor.points = false;
  c.add(floor);
  c.write_svg(out + "/precision_trajectory" + tag + ".svg");
}

// ---- front: strip2d front speed and roughness, seed to seed ----

struct FrontResult {
  double speed = 0, roughness = 0, seconds = 0, cell_steps = 0;
  std::int64_t steps = 0;
  double peak_mib = 0;
  bool ok = true;
  std::string message;
};

FrontResult front_run(const json& numerics, std::uint64_t seed, double width, double time, double blend) {
  json spec = {{"scene", "strip2d"}, {"seed", seed}, {"params", {{"width", width}, {"parallel_blend_sine", blend}}}, {"numerics", numerics},
               {"stop", {{"time", time}}}};
  Simulation sim(resolve(spec));
  FrontResult r;
  std::vector<double> t, h, w2;
  const double t0 = wall();
  for (double tm = 0.02; tm <= time + 1e-9; tm += 0.02) {
    if (!sim.advance_to(tm)) { r.ok = false; r.message = sim.message(); break; }
    const colony::Metrics m = sim.measure();
    if (tm >= 0.5 * time) { t.push_back(tm); h.push_back(m.front_position); w2.push_back(m.roughness); }
  }
  r.seconds = wall() - t0;
  r.steps = sim.steps();
  r.cell_steps = sim.cell_steps();
  if (r.ok) {
    r.speed = colony::fit_line(t, h).slope;
    double s = 0;
    for (double v : w2) s += v;
    r.roughness = s / static_cast<double>(w2.size());
  }
  return r;
}

// Runs each method on seeds 1..seeds, writes DIR/<name><tag>.csv (resumable: runs already in it,
// same label and seed, are read back, not redone), prints a markdown table, and charts front
// speed and roughness against wall time (DIR/<name>_speed<tag>.svg, <name>_roughness<tag>.svg).
void front_study(const std::string& out, const std::string& name, const std::vector<Method>& methods, int seeds,
                 double width, double time, double blend, const std::string& only);

void front(const std::string& out, int seeds, double width, double time, double blend, const std::string& only) {
  std::vector<Method> methods = {{"adaptive_euler", "adaptive_euler", {{"integrator", "adaptive_euler"}}}};
  for (double dt : {2e-5, 1e-5, 5e-6, 2.5e-6})
    methods.push_back({"explicit_euler dt " + fmt_g(dt), "explicit_euler", {{"integrator", "explicit_euler"}, {"dt", dt}}});
  for (double tol : {1e-1, 3e-2, 1e-2})
    methods.push_back({"rkc2 tol " + fmt_g(tol), "rkc2", {{"integrator", "rkc2"}, {"tolerance", tol}, {"skin", 1.0}, {"dt_max", 0.002}}});
  for (double tol : {1e-1, 3e-2, 1e-2})
    methods.push_back({"rkc1 tol " + fmt_g(tol), "rkc1", {{"integrator", "rkc1"}, {"tolerance", tol}, {"skin", 1.0}, {"dt_max", 0.002}}});
  methods.push_back({"rkc2 tol 0.03 skin 0.3", "rkc2 skin 0.3", {{"integrator", "rkc2"}, {"tolerance", 0.03}, {"skin", 0.3}, {"dt_max", 0.002}}});
  // Freezing side by side, with the default method.
  methods.push_back({"rkc2 tol 0.03 (freeze off)", "rkc2 freeze off",
                     {{"integrator", "rkc2"}, {"tolerance", 0.03}, {"skin", 1.0}, {"dt_max", 0.002}, {"freeze", false}}});
  for (double tol : {1e-1, 3e-2})
    methods.push_back({"ros2 tol " + fmt_g(tol), "ros2", {{"integrator", "ros2"}, {"tolerance", tol}, {"skin", 1.0}, {"dt_max", 0.002}}});
  front_study(out, "front", methods, seeds, width, time, blend, only);
}

// Freezing by depth behind the front (strip2d's numerics.freeze_depth) and by stillness
// (numerics.freeze, freeze_speed), with the default method: what each setting costs and moves,
// and the explicit baseline with and without it. "no freezing" integrates every cell and keeps
// them all (the depth past any colony's length). Run it long enough for the front to leave
// cells behind the growing layer: over 3 h on W = 60 um freezing pays 3.6x against none (over
// 1 h, stillness freezing on top of depth freezing paid 1.35x in the front table).
void freeze(const std::string& out, int seeds, double width, double time, double blend, const std::string& only) {
  const json rkc2 = {{"integrator", "rkc2"}, {"tolerance", 0.03}, {"skin", 1.0}, {"dt_max", 0.002}};
  auto with = [&](json extra) {
    json n = rkc2;
    for (auto& [k, v] : extra.items()) n[k] = v;
    return n;
  };
  std::vector<Method> methods = {{"no freezing", "no freezing", with({{"freeze", false}, {"freeze_depth", 1e6}})},
                                 {"still cells only (no depth)", "still only", with({{"freeze_depth", 1e6}})},
                                 {"depth default", "depth default", rkc2}};
  for (double depth : {80.0, 60.0, 40.0})
    methods.push_back({"depth " + fmt_g(depth) + " um", "depth " + fmt_g(depth), with({{"freeze_depth", depth}})});
  for (double speed : {20.0, 40.0})
    methods.push_back({"freeze_speed " + fmt_g(speed) + " um/h", "freeze_speed " + fmt_g(speed), with({{"freeze_speed", speed}})});
  // The baseline: explicit Euler at its step (2e-5 h ends unstable on one of three seeds of the
  // front table), as the field runs it (every cell integrated) and with the default freezing.
  const json euler = {{"integrator", "explicit_euler"}, {"dt", 1e-5}};
  methods.push_back({"explicit_euler dt 1e-05", "explicit_euler (freezing)", euler});
  methods.push_back({"explicit_euler dt " + fmt_g(1.4e-5), "explicit_euler (freezing)", {{"integrator", "explicit_euler"}, {"dt", 1.4e-5}}});
  json plain = euler;
  plain["freeze"] = false;
  plain["freeze_depth"] = 1e6;
  methods.push_back({"explicit_euler dt 1e-05 (no freezing)", "explicit_euler (no freezing)", plain});
  front_study(out, "freeze", methods, seeds, width, time, blend, only);
}

void front_study(const std::string& out, const std::string& name, const std::vector<Method>& methods, int seeds,
                 double width, double time, double blend, const std::string& only) {
  const std::string tag = blend == kDefaultBlend ? "" : "_blend" + fmt_g(blend);
  const std::string path = out + "/" + name + tag + ".csv";
  // Each row carries the strip's width and the run's length: a resumed study reuses only the
  // runs made with the same ones (a row cut short by a killed run is skipped, and redone).
  const std::string header = "family,label,seed,ok,seconds,steps,cell_steps,speed_um_per_h,roughness_um2,width_um,time_h";
  std::map<std::pair<std::string, int>, FrontResult> done;
  bool has_header = false;
  {
    std::ifstream in(path);
    std::string line;
    if (std::getline(in, line)) {
      if (line != header)
        throw std::runtime_error(path + " has another header than \"" + header + "\": move it away or rename it");
      has_header = true;
    }
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::size_t a = 0, b;
      while ((b = line.find(',', a)) != std::string::npos) { f.push_back(line.substr(a, b - a)); a = b + 1; }
      f.push_back(line.substr(a));
      if (f.size() != 11) continue;
      FrontResult r;
      try {
        auto same = [](double a, double b) { return std::fabs(a - b) <= 1e-5 * std::fabs(b); };  // 6 digits written
        if (!same(std::stod(f[9]), width) || !same(std::stod(f[10]), time)) continue;
        r.ok = f[3] == "1"; r.seconds = std::stod(f[4]); r.steps = std::stoll(f[5]); r.cell_steps = std::stod(f[6]);
        r.speed = std::stod(f[7]); r.roughness = std::stod(f[8]);
        r.message = r.ok ? "" : "unstable (see the earlier run)";
        done[{f[1], std::stoi(f[2])}] = r;
      } catch (const std::exception&) {
        continue;
      }
    }
  }
  for (const Method& m : methods)
    if (m.label.find(',') != std::string::npos || m.family.find(',') != std::string::npos)
      throw std::logic_error("a method's label or family has a comma, which the CSV cannot hold: " + m.label);
  std::ofstream csv(path, std::ios::app);
  if (!has_header) csv << header << '\n';
  std::printf("| method | wall (s) per run | steps | mobile cells per step | cell-steps/s | front speed (um/h) | roughness (um^2) |\n"
              "|---|---|---|---|---|---|---|\n");
  std::map<std::string, Series> vs, rs;
  for (const Method& m : methods) {
    if (!only.empty() && m.label.find(only) == std::string::npos) continue;
    std::vector<double> v, w, sec, cs, st, mob;
    bool ok = true;
    std::string why;
    for (int s = 1; s <= seeds; ++s) {
      FrontResult r;
      if (auto it = done.find({m.label, s}); it != done.end()) {
        r = it->second;
      } else {
        r = front_run(m.numerics, static_cast<std::uint64_t>(s), width, time, blend);
        csv << m.family << ',' << m.label << ',' << s << ',' << r.ok << ',' << r.seconds << ',' << r.steps << ','
            << r.cell_steps << ',' << r.speed << ',' << r.roughness << ',' << width << ',' << time << '\n';
        csv.flush();
      }
      if (!r.ok) { ok = false; why = r.message; break; }
      v.push_back(r.speed); w.push_back(r.roughness); sec.push_back(r.seconds);
      cs.push_back(r.cell_steps / r.seconds); st.push_back(static_cast<double>(r.steps));
      mob.push_back(r.cell_steps / static_cast<double>(std::max<std::int64_t>(r.steps, 1)));
    }
    if (!ok) {
      std::printf("| %s | unstable: %s | | | | | |\n", m.label.c_str(), why.c_str());
      continue;
    }
    auto mean = [](const std::vector<double>& a) { double s = 0; for (double x : a) s += x; return s / a.size(); };
    auto se = [&](const std::vector<double>& a) {
      const double mu = mean(a);
      double s = 0;
      for (double x : a) s += (x - mu) * (x - mu);
      return a.size() > 1 ? std::sqrt(s / (a.size() - 1) / a.size()) : 0.0;
    };
    std::printf("| %s | %.3g | %.0f | %.0f | %.3g | %.2f +- %.2f | %.3g +- %.2g |\n", m.label.c_str(), mean(sec), mean(st),
                mean(mob), mean(cs), mean(v), se(v), mean(w), se(w));
    std::fflush(stdout);
    Series& a = vs[m.family];
    a.name = m.family;
    a.x.push_back(mean(sec)); a.y.push_back(mean(v)); a.yerr.push_back(se(v));
    Series& b = rs[m.family];
    b.name = m.family;
    b.x.push_back(mean(sec)); b.y.push_back(mean(w)); b.yerr.push_back(se(w));
  }
  const std::string scene = "strip2d W = " + fmt_g(width) + " um to " + fmt_g(time) + " h";
  Chart cv(scene + ": front speed against wall time (" + std::to_string(seeds) + " seeds, error bars: standard error)",
           "wall time per run (s)", "front speed (um/h)", true, false);
  for (auto& [k, s] : vs) cv.add(s);
  cv.write_svg(out + "/" + name + "_speed" + tag + ".svg");
  Chart cr(scene + ": roughness against wall time", "wall time per run (s)", "roughness (um^2)", true, false);
  for (auto& [k, s] : rs) cr.add(s);
  cr.write_svg(out + "/" + name + "_roughness" + tag + ".svg");
  std::printf("peak memory %.0f MiB\n", peak_rss_mib());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_numerics stability|precision|front|freeze [--out DIR] [--threads N] [--seeds N] [--width W] [--time T]\n");
    return 2;
  }
  const std::string what = argv[1];
  std::string out = "docs/numerics";
  int threads = 2, seeds = 3;
  double width = 60, time = 1.2, blend = kDefaultBlend;
  bool growth = false;
  std::string only;
  for (int i = 2; i < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--growth") { growth = true; --i; continue; }
    if (i + 1 >= argc) { std::fprintf(stderr, "bench_numerics: %s needs a value\n", a.c_str()); return 2; }
    if (a == "--out") out = argv[i + 1];
    else if (a == "--threads") threads = std::atoi(argv[i + 1]);
    else if (a == "--seeds") seeds = std::atoi(argv[i + 1]);
    else if (a == "--width") width = std::atof(argv[i + 1]);
    else if (a == "--time") time = std::atof(argv[i + 1]);
    else if (a == "--blend") blend = std::atof(argv[i + 1]);
    else if (a == "--only") only = argv[i + 1];
    else { std::fprintf(stderr, "bench_numerics: unknown option %s\n", a.c_str()); return 2; }
  }
  omp_set_num_threads(threads);
  std::filesystem::create_directories(out);
  try {
    if (what == "stability") stability(out);
    else if (what == "precision") precision(out, blend, growth);
    else if (what == "front") front(out, seeds, width, time, blend, only);
    else if (what == "freeze") freeze(out, seeds, width, time, blend, only);
    else { std::fprintf(stderr, "bench_numerics: unknown study %s\n", what.c_str()); return 2; }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_numerics: %s\n", e.what());
    return 1;
  }
  return 0;
}
