// bench_from_state: one colony state, continued under several numerics, side by side in one
// process: the reference a large run's accuracy is judged against without growing the colony
// again (issue 32: the front speed over the last part of a 1e7-cell run against tighter
// numerics, both from the same state).
//
//   bench_from_state RESULT.h5 --cells N [--numerics JSON]... [--sample 0.01] [--threads 2]
//                    [--out FILE.csv]
//
// RESULT.h5: a finished result file (its /checkpoint/state) or, if none is there yet, the
// newest intact checkpoint in its work folder (RESULT.h5.partial/checkpoint). The first run
// continues with the spec's own numerics; each --numerics JSON is merged into the spec's
// "numerics" and resolved (derived defaults follow it) for one more run. Each run goes until
// N cells (or the spec's stop time), measuring the front every --sample colony-hours, and
// reports its wall time, steps, force evaluations, peak memory so far, and the front speed over
// the window: the least-squares slope of the mean front position, with its standard error.
#include <omp.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/run_spec.hpp"
#include "bench/peak_memory.hpp"
#include "engine/agents2d/simulation.hpp"
#include "engine/core/run.hpp"
#include "engine/core/support.hpp"
#include "engine/output/h5_writer.hpp"

namespace {

using nlohmann::json;

struct Source {
  std::string spec, state;
  std::string what;  // where the state came from, for the report
};

Source read_source(const std::string& path) {
  if (std::filesystem::exists(path)) {
    colony::FinalState f = colony::read_final_state(path);
    if (f.state.empty()) throw std::runtime_error(path + " holds no final state (/checkpoint/state)");
    return {f.resolved_spec, std::move(f.state), path + " /checkpoint/state"};
  }
  std::vector<colony::Checkpoint> cs = colony::ResultWriter::checkpoints(path);
  if (cs.empty()) throw std::runtime_error("no result file " + path + " and no intact checkpoint in its work folder");
  return {cs.front().spec, std::move(cs.front().state), cs.front().file};
}

int usage(const char* why) {
  std::fprintf(stderr, "bench_from_state: %s\nusage: bench_from_state RESULT.h5 --cells N [--numerics JSON]... "
               "[--sample 0.01] [--threads 2] [--out FILE.csv]\n", why);
  return 2;
}

// Each variant's run from the state at `path`, reported as a markdown table (and to `out`).
int continue_runs(const std::string& path, const std::vector<std::string>& variants, double cells, double sample,
                  const std::string& out) {
  const Source src = read_source(path);
  json spec = json::parse(src.spec);
  spec.erase("derived");  // what resolving says of the spec, not part of it
  // Every variant's numerics resolved before any run: a bad one fails now, not after an hour.
  std::vector<colony::Numerics> numerics(variants.size());
  for (std::size_t v = 1; v < variants.size(); ++v) {
    json changed = spec;
    changed["numerics"].merge_patch(json::parse(variants[v]));
    numerics[v] = colony::api::resolve_spec(changed).config.numerics;
  }
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(out.empty() ? nullptr : std::fopen(out.c_str(), "w"),
                                                           &std::fclose);
  std::FILE* csv = file.get();  // closed whichever way this returns
  if (!out.empty() && !csv) { std::perror(out.c_str()); return 1; }
  if (csv) std::fprintf(csv, "run,numerics,time,front_position,cells\n");
  std::printf("state: %s\n", src.what.c_str());
  std::printf("| run | numerics | from t (h) | to t (h) | cells | wall (s) | steps | force evaluations | front speed (um/h) | peak RSS so far (MiB) |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (std::size_t v = 0; v < variants.size(); ++v) {
    const colony::RunConfig base = colony::api::resolve_spec(spec).config;
    colony::Simulation sim(base);
    colony::load_model_state(sim, src.state);
    if (v > 0) sim.set_numerics(numerics[v]);
    const double t0 = sim.time();
    const std::int64_t s0 = sim.steps(), e0 = sim.profile().force_evals;
    const double w0 = colony::wall_seconds();
    std::vector<double> ts, fs;
    // The numerics as a CSV field: quoted, its quotes doubled (RFC 4180).
    std::string field = variants[v].empty() ? "spec" : variants[v];
    for (std::size_t q = field.find('"'); q != std::string::npos; q = field.find('"', q + 2)) field.insert(q, 1, '"');
    auto record = [&]() {
      const colony::Metrics m = sim.measure();
      ts.push_back(m.time);
      fs.push_back(m.front_position);
      if (csv) std::fprintf(csv, "%zu,\"%s\",%.9g,%.9g,%lld\n", v, field.c_str(),
                            m.time, m.front_position, static_cast<long long>(m.cells));
      return m;
    };
    colony::Metrics m = record();
    const double t_stop = base.stop.time;
    while (static_cast<double>(m.cells) < cells && sim.time() < t_stop) {
      if (!sim.advance_to(std::min(t_stop, sim.time() + sample))) {
        std::fprintf(stderr, "run %zu stopped: %s\n", v, sim.message().c_str());
        break;
      }
      m = record();
    }
    const colony::LinearFit fit = colony::fit_line(ts, fs);
    std::printf("| %zu | %s | %.4f | %.4f | %lld | %.1f | %lld | %lld | %.3f +- %.3f | %.0f |\n", v,
                variants[v].empty() ? "the spec's" : variants[v].c_str(), t0, sim.time(),
                static_cast<long long>(m.cells), colony::wall_seconds() - w0,
                static_cast<long long>(sim.steps() - s0), static_cast<long long>(sim.profile().force_evals - e0),
                fit.slope, fit.slope_error, colony::bench::peak_rss_mib());
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path, out;
  std::vector<std::string> variants{""};
  double cells = 0, sample = 0.01;
  int threads = 2;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument("no value given");
      return argv[++i];
    };
    try {
      if (a == "--cells") cells = std::stod(value());
      else if (a == "--numerics") {
        variants.push_back(value());
        const json n = json::parse(variants.back(), nullptr, false);
        if (!n.is_object()) return usage("--numerics: needs a JSON object, e.g. '{\"tolerance\": 0.05}'");
      }
      else if (a == "--sample") sample = std::stod(value());
      else if (a == "--threads") threads = std::stoi(value());
      else if (a == "--out") out = value();
      else if (!a.empty() && a[0] != '-' && path.empty()) path = a;
      else return usage(("unknown argument " + a).c_str());
    } catch (const std::invalid_argument& e) {  // std::stod/stoi's, or a missing value
      return usage((a + ": needs a number (" + e.what() + ")").c_str());
    } catch (const std::out_of_range&) {
      return usage((a + ": out of range").c_str());
    }
  }
  if (path.empty()) return usage("needs a result file");
  if (!(cells > 0)) return usage("--cells must be a positive number");
  if (!(sample > 0)) return usage("--sample must be positive (colony-hours)");
  omp_set_num_threads(threads);
  try {
    return continue_runs(path, variants, cells, sample, out);
  } catch (const std::exception& e) {  // an unreadable file, a spec or numerics that do not resolve
    std::fprintf(stderr, "bench_from_state: %s\n", e.what());
    return 1;
  }
}
