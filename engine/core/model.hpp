// A model: one rung of the ladder (MODEL.md section 1). Every scene is a Model, whatever its
// state is made of (2D agents, 1D agents, a 1D PDE), so that one run loop (run.hpp) drives them
// all, writes one file layout, and reports the same progress and metrics.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/scenes/measurements.hpp"

namespace colony {

class ResultWriter;

// LimitReached: stopped by a safety limit (RunLimits), not by the spec's stop condition.
enum class RunStatus { Running, Successful, Unstable, Cancelled, LimitReached, Suspended };
const char* status_name(RunStatus s);

class Model {
 public:
  virtual ~Model() = default;

  virtual const RunConfig& config() const = 0;
  // Advances one step. false ends the run: status() says why (Unstable, or Successful when the
  // model reached a bound it states, e.g. the front reached the end of a 1D domain).
  virtual bool step() = 0;
  virtual Metrics measure() = 0;
  virtual double time() const = 0;
  virtual std::int64_t steps() const = 0;
  virtual std::int64_t cell_count() const = 0;  // agents alive; 0 for a continuum model
  virtual double cell_steps() const = 0;        // unknowns integrated, summed over steps

  // The result file: the box (period, dimension) once, then a snapshot of the state.
  virtual void write_metadata(ResultWriter& w) const = 0;
  virtual void write_snapshot(ResultWriter& w) const = 0;
  virtual std::vector<std::pair<std::string, double>> timing() const = 0;
  // The complete state between two steps (checkpoints): load_state() on a model made from the
  // same config continues exactly as this one would. load_state throws StateError for a state
  // it cannot take (damaged, of another scene, of another size).
  virtual void save_state(StateWriter& w) const = 0;
  virtual void load_state(StateReader& r) = 0;
  // true: save_state leaves out the counts of work done (/timing's counters), for the final
  // state a result file keeps. A resumed run re-evaluates the forces an uninterrupted one had
  // cached, so its counts differ by that work; the file must not (a continuation counts anew).
  void set_state_without_work_counts(bool on) { state_without_work_counts_ = on; }

  RunStatus status() const { return status_; }
  const std::string& message() const { return message_; }
  void set_status(RunStatus s, std::string message) { status_ = s; message_ = std::move(message); }

 protected:
  bool state_without_work_counts_ = false;
  bool fail(const std::string& what) {
    status_ = RunStatus::Unstable;
    message_ = what;
    return false;
  }
  bool finish(const std::string& why) {
    status_ = RunStatus::Successful;
    message_ = why;
    return false;
  }

 private:
  RunStatus status_ = RunStatus::Running;
  std::string message_;
};

// The model a config names: Simulation (2D agents), Agents1D, or one of the continuum models.
std::unique_ptr<Model> make_model(const RunConfig& config);

}  // namespace colony
