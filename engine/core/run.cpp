#include "engine/core/run.hpp"

#include "engine/core/support.hpp"
#include "engine/output/state_archive.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <cmath>
#include <cstdio>

namespace colony {

namespace {
std::string format_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

// The run loop's own state: what, with the model's, a checkpoint holds.
struct LoopState {
  double next_metrics = 0, next_snapshot = 0;
  double front0 = 0, front_moved = 0;
  std::int64_t samples = 0, snapshots = 0;  // in this file (the limits count them)
};
template <class Archive, class State>
void loop_state(Archive& a, State& s) {
  a.io("run.next_metrics", s.next_metrics);
  a.io("run.next_snapshot", s.next_snapshot);
  a.io("run.front0", s.front0);
  a.io("run.front_moved", s.front_moved);
  a.io("run.samples", s.samples);
  a.io("run.snapshots", s.snapshots);
}

double unix_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

void load_model_state(Model& model, std::string state) {
  StateReader r(std::move(state));
  LoopState L;
  loop_state(r, L);
  model.load_state(r);
}

StateSummary summarize_state(const RunConfig& config, const std::string& state) {
  const std::unique_ptr<Model> m = make_model(config);
  load_model_state(*m, state);
  StateSummary s;
  s.steps = m->steps();
  s.cells = m->cell_count();
  s.time = m->time();
  return s;
}

RunOutcome run_simulation(Model& sim, ResultWriter* writer, RunObserver* observer, const RunOptions& opt) {
  RunObserver none;
  RunObserver& obs = observer ? *observer : none;
  const RunConfig& cfg = sim.config();
  const StopCondition& stop = cfg.stop;
  const OutputSchedule& out = cfg.output;
  const double t_start = wall_seconds();
  double wall_before = 0;  // of the attempts before this one
  int attempt = 1, checkpoints = 0;
  double checkpoint_seconds = 0;
  auto elapsed = [&] { return wall_before + (wall_seconds() - t_start); };
  LoopState L;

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
  auto progress = [&]() {
    Progress p;
    p.step = sim.steps();
    p.cells = sim.cell_count();
    p.time = sim.time();
    p.wall_seconds = elapsed();
    p.cell_steps = sim.cell_steps();
    double f = stop.has_time() ? sim.time() / stop.time : 0.0;
    // Cell counts grow exponentially at first: report their share on a log scale.
    if (stop.has_cells() && stop.cells > 1) f = std::max(f, std::log(std::max<double>(p.cells, 1)) / std::log(static_cast<double>(stop.cells)));
    if (stop.front_distance) f = std::max(f, L.front_moved / *stop.front_distance);
    if (stop.wall_seconds) f = std::max(f, p.wall_seconds / *stop.wall_seconds);
    p.fraction = std::clamp(f, 0.0, 1.0);
    p.eta_seconds = p.fraction > 1e-6 ? p.wall_seconds * (1 - p.fraction) / p.fraction : -1;
    obs.on_progress(p);
  };
  // The state between two steps, as one archive: the loop's, then the model's. Counted first
  // (no bytes copied), then handed to the writer's sink straight from the model's arrays, so
  // that it is never held whole (a 1e6-cell state was 268 MB before the archive).
  auto write_state = [&](StateWriter& w) {
    loop_state(w, L);
    sim.save_state(w);
  };
  auto state_size = [&]() {
    StateWriter size = StateWriter::counting();
    write_state(size);
    return size.size();
  };
  // Checkpoints are written on the writer's own thread: reported here once durable.
  // A checkpoint that could not be written (a full disk) does not stop the run: the one before
  // stays, and the result says how many failed and why.
  int failed_checkpoints = 0;
  std::string checkpoint_failure;
  auto report_checkpoints = [&](bool wait) {
    if (!writer) return;
    try {
      if (wait) writer->wait_checkpoint();
    } catch (const std::exception& e) {
      ++failed_checkpoints;
      checkpoint_failure = e.what();
    }
    if (auto done = writer->completed_checkpoint()) obs.on_checkpoint(*done);
  };
  double next_checkpoint = t_start + opt.checkpoint_seconds;
  auto take_checkpoint = [&]() {
    const double c0 = wall_seconds();
    Checkpoint c;
    c.spec = opt.spec;
    c.step = sim.steps();
    c.time = sim.time();
    c.wall_seconds = elapsed();
    c.attempt = attempt;
    c.taken_at = unix_seconds();
    try {
      writer->checkpoint(c, state_size(), write_state);  // throws the previous one's failure, or this one's lack of space
      ++checkpoints;
    } catch (const std::logic_error&) {
      throw;  // a state that is not the size it was counted at: a bug, not a full disk
    } catch (const std::exception& e) {
      ++failed_checkpoints;
      checkpoint_failure = e.what();
    }
    const double c1 = wall_seconds();
    checkpoint_seconds += c1 - c0;
    next_checkpoint = c1 + opt.checkpoint_seconds;
  };

  if (opt.resume) {
    if (!writer) throw std::invalid_argument("run_simulation: resuming needs the writer of the checkpoint's work folder");
    // The file as it was at the checkpoint (metadata, then the journal's frames), the loop and
    // the model as they were: the next step is the one the interrupted run would have taken.
    sim.write_metadata(*writer);
    writer->resume(*opt.resume);
    StateReader r(std::move(opt.resume->state));
    loop_state(r, L);
    sim.load_state(r);
    if (opt.loaded) opt.loaded();
    writer->resumed();
    if (opt.parent) writer->write_parent(opt.parent->file, opt.parent->job, opt.parent->step, opt.parent->time);
    wall_before = opt.resume->wall_seconds;
    attempt = opt.resume->attempt + 1;
    obs.on_resumed(*opt.resume, writer->temporary_path());
  } else {
    if (opt.start_state) {
      StateReader r(*opt.start_state);
      loop_state(r, L);
      sim.load_state(r);
    }
    if (writer) sim.write_metadata(*writer);
    if (writer && opt.parent) writer->write_parent(opt.parent->file, opt.parent->job, opt.parent->step, opt.parent->time);
    const Metrics first = sample();
    if (!opt.start_state) {
      L.front0 = first.front_position;
      L.next_metrics = out.metrics_interval;
      L.next_snapshot = out.snapshot_interval;
    }
    snapshot();
    L.samples = L.snapshots = 1;
  }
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
    if (L.snapshots >= lim.snapshots)
      return "stopped at the limit of " + std::to_string(lim.snapshots) + " snapshots (" + lim.origin + ")";
    if (L.samples >= lim.metrics_samples)
      return "stopped at the limit of " + std::to_string(lim.metrics_samples) + " metrics samples (" + lim.origin + ")";
    return "";
  };
  double next_progress = t_start + opt.progress_seconds;
  bool sampled_now = true, snapped_now = true, suspended = false;
  std::string reason;

  while (true) {
    // Cleared before the step: a model that ends successfully inside step() (a 1D front at
    // its domain bound) has a new state to sample and write.
    sampled_now = snapped_now = false;
    if (!sim.step()) break;
    const double t = sim.time();
    if (t >= L.next_metrics * (1 - 1e-12)) {
      const Metrics m = sample();
      L.front_moved = m.front_position - L.front0;
      sampled_now = true;
      ++L.samples;
      L.next_metrics = next_after(t, out.metrics_interval);
    }
    if (t >= L.next_snapshot * (1 - 1e-12)) {
      snapshot();
      snapped_now = true;
      ++L.snapshots;
      L.next_snapshot = next_after(t, out.snapshot_interval);
    }
    const double w = wall_seconds();
    const double total = wall_before + (w - t_start);
    if (w >= next_progress) { progress(); next_progress = w + opt.progress_seconds; }
    if (stop.has_time() && t >= stop.time * (1 - 1e-12)) { reason = "reached stop.time"; break; }
    if (stop.has_cells() && sim.cell_count() > 0 && sim.cell_count() >= stop.cells) { reason = "reached stop.cells"; break; }
    if (stop.front_distance && L.front_moved >= *stop.front_distance) { reason = "reached stop.front_distance"; break; }
    if (stop.wall_seconds && total >= *stop.wall_seconds) { reason = "reached stop.wall_seconds"; break; }
    if (obs.cancel_requested()) {
      sim.set_status(RunStatus::Cancelled, "cancelled at t = " + std::to_string(t) + " h");
      break;
    }
    if (std::string why = limit_reached(total); !why.empty()) {
      sim.set_status(RunStatus::LimitReached, why + " at t = " + format_number(t) + " h");
      break;
    }
    if (obs.suspend_requested()) {
      suspended = true;
      break;
    }
    // Between two steps, where a resumed run starts: the wall clock says when, never what.
    if (writer && w >= next_checkpoint) take_checkpoint();
    report_checkpoints(false);
  }

  RunOutcome o;
  auto outcome = [&] {
    o.status = sim.status();
    o.message = sim.message();
    o.steps = sim.steps();
    o.cells = sim.cell_count();
    o.time = sim.time();
    o.wall_seconds = wall_seconds() - t_start;
    o.total_wall_seconds = elapsed();
    o.attempt = attempt;
    o.checkpoints = checkpoints;
    if (failed_checkpoints > 0)
      o.message += " (" + std::to_string(failed_checkpoints) + " checkpoint(s) failed, the last: " + checkpoint_failure + ")";
  };
  if (suspended) {
    // A checkpoint to go on from, and the work folder kept: nothing is committed.
    if (writer) {
      take_checkpoint();
      try {
        writer->keep_for_resume();  // waits for it; the earlier ones stay if it failed
      } catch (const std::exception& e) {
        ++failed_checkpoints;
        checkpoint_failure = e.what();
      }
      report_checkpoints(true);
    }
    sim.set_status(RunStatus::Suspended, "suspended at t = " + format_number(sim.time()) + " h (step " +
                                             std::to_string(sim.steps()) + "), to be resumed from its checkpoint");
    progress();
    outcome();
    return o;
  }

  if (sim.status() == RunStatus::Running) sim.set_status(RunStatus::Successful, reason);
  // An unstable state is not written: the file keeps the last finite frame.
  if (sim.status() != RunStatus::Unstable) {
    if (!sampled_now) sample();
    if (!snapped_now) snapshot();
    // What a continuation starts from (colony continue): without the counts of work done,
    // which a resumed run's re-evaluations change and the file must not show.
    if (writer) {
      sim.set_state_without_work_counts(true);
      writer->write_final_state(state_size(), write_state);
      sim.set_state_without_work_counts(false);
    }
  }
  report_checkpoints(true);
  progress();
  outcome();
  if (writer) {
    std::vector<std::pair<std::string, double>> t = {{"wall_seconds", o.wall_seconds},
                                                     {"total_wall_seconds", o.total_wall_seconds},
                                                     {"attempt", static_cast<double>(attempt)},
                                                     {"checkpoints", static_cast<double>(checkpoints)},
                                                     {"checkpoint_seconds", checkpoint_seconds},
                                                     {"failed_checkpoints", static_cast<double>(failed_checkpoints)},
                                                     {"checkpoint_write_seconds", writer->checkpoint_write_seconds()},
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
