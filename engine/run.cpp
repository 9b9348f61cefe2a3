#include "engine/run.hpp"

#include "engine/support.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace colony {

namespace {
std::string format_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}
}  // namespace

RunOutcome run_simulation(Model& sim, ResultWriter* writer, RunObserver* observer,
                          double progress_seconds) {
  RunObserver none;
  RunObserver& obs = observer ? *observer : none;
  const RunConfig& cfg = sim.config();
  const StopCondition& stop = cfg.stop;
  const OutputSchedule& out = cfg.output;
  const double t_start = wall_seconds();

  auto snapshot = [&]() {
    if (!writer) return;
    sim.write_snapshot(*writer);
    writer->flush();
    obs.on_snapshot(writer->temporary_path());
  };
  auto sample = [&]() {
    const Metrics m = sim.measure();
    if (writer) writer->append_observables(m);
    obs.on_metrics(m);
    return m;
  };
  auto progress = [&](double front_moved) {
    Progress p;
    p.step = sim.steps();
    p.cells = sim.cell_count();
    p.time = sim.time();
    p.wall_seconds = wall_seconds() - t_start;
    p.cell_steps = sim.cell_steps();
    double f = stop.has_time() ? sim.time() / stop.time : 0.0;
    // Cell counts grow exponentially at first: report their share on a log scale.
    if (stop.has_cells() && stop.cells > 1) f = std::max(f, std::log(std::max<double>(p.cells, 1)) / std::log(static_cast<double>(stop.cells)));
    if (stop.front_distance) f = std::max(f, front_moved / *stop.front_distance);
    if (stop.wall_seconds) f = std::max(f, p.wall_seconds / *stop.wall_seconds);
    p.fraction = std::clamp(f, 0.0, 1.0);
    p.eta_seconds = p.fraction > 1e-6 ? p.wall_seconds * (1 - p.fraction) / p.fraction : -1;
    obs.on_progress(p);
  };

  if (writer) sim.write_metadata(*writer);
  const Metrics first = sample();
  const double front0 = first.front_position;
  double front_moved = 0;
  snapshot();
  double next_metrics = out.metrics_interval, next_snapshot = out.snapshot_interval;
  std::int64_t samples = 1, snapshots = 1;
  // The first multiple of `interval` after t. Computed, not stepped to: a step may cross many
  // sample times, and adding an interval too small to change the sum would never end.
  auto next_after = [](double t, double interval) {
    const double k = std::floor(t * (1 + 1e-12) / interval) + 1;
    return k * interval;
  };
  // Which safety limit (RunLimits) the run has reached, or "".
  auto limit_reached = [&](double wall) -> std::string {
    const RunLimits& lim = cfg.limits;
    if (sim.cell_count() >= lim.cells)
      return "stopped at the limit of " + std::to_string(lim.cells) + " cells (" + lim.origin + ")";
    if (lim.wall_seconds && wall >= *lim.wall_seconds)
      return "stopped at the limit of " + format_number(*lim.wall_seconds) + " s of wall time (" + lim.origin + ")";
    if (lim.result_bytes && writer && writer->bytes() >= *lim.result_bytes)
      return "stopped at the limit of " + std::to_string(*lim.result_bytes) + " bytes of result file (" + lim.origin + ")";
    if (snapshots >= lim.snapshots)
      return "stopped at the limit of " + std::to_string(lim.snapshots) + " snapshots (" + lim.origin + ")";
    if (samples >= lim.metrics_samples)
      return "stopped at the limit of " + std::to_string(lim.metrics_samples) + " metrics samples (" + lim.origin + ")";
    return "";
  };
  double next_progress = t_start + progress_seconds;
  bool sampled_now = true, snapped_now = true;
  std::string reason;

  while (true) {
    // Cleared before the step: a model that ends successfully inside step() (a 1D front at
    // its domain bound) has a new state to sample and write.
    sampled_now = snapped_now = false;
    if (!sim.step()) break;
    const double t = sim.time();
    if (t >= next_metrics * (1 - 1e-12)) {
      const Metrics m = sample();
      front_moved = m.front_position - front0;
      sampled_now = true;
      ++samples;
      next_metrics = next_after(t, out.metrics_interval);
    }
    if (t >= next_snapshot * (1 - 1e-12)) {
      snapshot();
      snapped_now = true;
      ++snapshots;
      next_snapshot = next_after(t, out.snapshot_interval);
    }
    const double w = wall_seconds();
    if (w >= next_progress) { progress(front_moved); next_progress = w + progress_seconds; }
    if (stop.has_time() && t >= stop.time * (1 - 1e-12)) { reason = "reached stop.time"; break; }
    if (stop.has_cells() && sim.cell_count() > 0 && sim.cell_count() >= stop.cells) { reason = "reached stop.cells"; break; }
    if (stop.front_distance && front_moved >= *stop.front_distance) { reason = "reached stop.front_distance"; break; }
    if (stop.wall_seconds && w - t_start >= *stop.wall_seconds) { reason = "reached stop.wall_seconds"; break; }
    if (obs.cancel_requested()) {
      sim.set_status(RunStatus::Cancelled, "cancelled at t = " + std::to_string(t) + " h");
      break;
    }
    if (std::string why = limit_reached(w - t_start); !why.empty()) {
      sim.set_status(RunStatus::LimitReached, why + " at t = " + format_number(t) + " h");
      break;
    }
  }

  if (sim.status() == RunStatus::Running) sim.set_status(RunStatus::Successful, reason);
  // An unstable state is not written: the file keeps the last finite frame.
  if (sim.status() != RunStatus::Unstable) {
    if (!sampled_now) sample();
    if (!snapped_now) snapshot();
  }
  progress(front_moved);

  RunOutcome o;
  o.status = sim.status();
  o.message = sim.message();
  o.steps = sim.steps();
  o.cells = sim.cell_count();
  o.time = sim.time();
  o.wall_seconds = wall_seconds() - t_start;
  if (writer) {
    std::vector<std::pair<std::string, double>> t = {{"wall_seconds", o.wall_seconds},
                                                     {"steps", static_cast<double>(o.steps)}};
    for (auto& kv : sim.timing()) t.push_back(kv);
    const double cs = sim.cell_steps();
    t.push_back({"cell_steps", cs});
    t.push_back({"cell_steps_per_second", o.wall_seconds > 0 ? cs / o.wall_seconds : 0});
    writer->write_timing(t);
    writer->set_status(status_name(o.status), o.message);
    writer->commit();
  }
  return o;
}

}  // namespace colony
