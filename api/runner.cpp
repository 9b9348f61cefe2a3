#include "api/runner.hpp"

#include <omp.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "engine/output/h5_writer.hpp"
#include "engine/output/state_archive.hpp"
#include "results/xdmf.hpp"

namespace colony::api {

using nlohmann::json;

namespace {

// The first place two JSON values differ, as a field path ("params.width: 30 here, 40 in the
// checkpoint").
std::string first_difference(const json& a, const json& b, const std::string& path = "") {
  if (a.is_object() && b.is_object()) {
    for (const auto& [k, v] : a.items()) {
      const std::string p = path.empty() ? k : path + "." + k;
      if (!b.contains(k)) return p + " (not in the checkpoint's spec)";
      if (std::string d = first_difference(v, b.at(k), p); !d.empty()) return d;
    }
    for (const auto& [k, v] : b.items())
      if (!a.contains(k)) return (path.empty() ? k : path + "." + k) + " (only in the checkpoint's spec)";
    return "";
  }
  if (a != b) return path + ": " + a.dump() + " now, " + b.dump() + " in the checkpoint";
  return "";
}

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

void write_sidecar(const std::string& output_path, RunOutcome& o) {
  // The XDMF sidecar beside it (OUT.h5 -> OUT.xmf), for ParaView. Not part of the result: if it
  // cannot be written the run still stands (colony xdmf OUT.h5 writes it again).
  std::filesystem::path xmf(output_path);
  xmf.replace_extension(".xmf");
  if (xmf.string() == output_path) return;
  try {
    results::write_xdmf(output_path, xmf.string(), std::filesystem::path(output_path).filename().string());
  } catch (const std::exception& e) {
    o.message += " (no XDMF sidecar: " + std::string(e.what()) + ")";
  }
}

// Resumes from the newest usable checkpoint of this spec; false when there is none (or every
// one was refused), and the run must start over.
bool try_resume(const ResolvedSpec& spec, const std::string& output_path, RunObserver* observer, RunOptions ro,
                const FileRunOptions& fo, RunOutcome& o) {
  auto note = [&](const std::string& s) {
    if (fo.note) fo.note(s);
  };
  std::vector<std::string> refused;
  std::vector<Checkpoint> found = ResultWriter::checkpoints(output_path, &refused);
  for (const auto& r : refused) note("refused a damaged checkpoint: " + r);
  for (Checkpoint& c : found) {
    if (c.spec != ro.spec) {
      std::string diff;
      try {
        diff = first_difference(json::parse(ro.spec), json::parse(c.spec));
      } catch (const std::exception&) {
        diff = "the checkpoint's spec is not JSON";
      }
      const std::string why = output_path + " holds a checkpoint of another spec (" + diff + ")";
      if (fo.refuse_other_spec)
        throw ResumeConflict(why + "; run with --fresh to start over, or give another output file");
      note(why + ": starting over");
      return false;
    }
    try {
      const std::unique_ptr<Model> model = make_model(spec.config);
      ResultWriter writer(output_path, true);
      ro.resume = &c;
      ro.loaded = [&found] {
        for (Checkpoint& k : found) std::string().swap(k.state);
      };
      note("resuming " + output_path + " from its checkpoint at t = " + number(c.time) + " h (step " +
           std::to_string(c.step) + ", taken " + utc_rfc3339(c.taken_at) + " by attempt " + std::to_string(c.attempt) + ")");
      o = run_simulation(*model, &writer, observer, ro);
      return true;
    } catch (const StateError& e) {
      note("cannot resume from the checkpoint at step " + std::to_string(c.step) + ": " + e.what());
    }
  }
  if (!found.empty() || !refused.empty()) note("no usable checkpoint: starting over");
  return false;
}

}  // namespace

std::string utc_rfc3339(double unix_seconds) {
  const std::time_t t = static_cast<std::time_t>(unix_seconds);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string resume_key(const json& resolved) {
  json k = resolved;
  if (k.contains("output") && k["output"].is_object()) k["output"].erase("checkpoint_interval");
  return k.dump();
}

RunOutcome run_to_file(const ResolvedSpec& spec, const std::string& output_path, RunObserver* observer, int threads,
                       const FileRunOptions& fo) {
  if (threads > 0) omp_set_num_threads(threads);
  RunOptions ro;
  ro.spec = resume_key(spec.resolved);
  ro.checkpoint_seconds = spec.config.output.checkpoint_interval;
  RunOutcome o;
  if (fo.fresh || !try_resume(spec, output_path, observer, ro, fo, o)) {
    const std::unique_ptr<Model> model = make_model(spec.config);
    ResultWriter writer(output_path);
    o = run_simulation(*model, &writer, observer, ro);
  }
  if (o.status != RunStatus::Suspended) write_sidecar(output_path, o);
  return o;
}

ResolvedSpec continuation_spec(const std::string& parent_file, const json& stop, const RunLimits& limits) {
  const FinalState parent = read_final_state(parent_file);
  if (parent.state.empty())
    throw std::runtime_error(parent_file + " holds no final state to continue from (status " + parent.status +
                             (parent.status == "unstable" ? ": an unstable run ends in no usable state" : "") + ")");
  json spec = json::parse(parent.resolved_spec);
  if (!stop.is_object()) throw SpecError("stop", "must be an object (the new stop condition, e.g. {\"time\": 10})");
  spec["stop"] = stop;
  spec.erase("derived");
  ResolvedSpec r = resolve_spec(spec, std::nullopt, limits);
  // A stop the parent has met already would end the continuation at its first step.
  const StateSummary end = summarize_state(r.config, parent.state);
  if (r.config.stop.has_time() && r.config.stop.time <= end.time * (1 + 1e-12))
    throw SpecError("stop.time", "must be later than where the parent ended (t = " + number(end.time) + " h)");
  if (r.config.stop.has_cells() && r.config.stop.cells <= end.cells)
    throw SpecError("stop.cells", "must be more than the parent's " + std::to_string(end.cells) + " cells");
  return r;
}

RunOutcome continue_to_file(const std::string& parent_file, const std::string& parent_job, const ResolvedSpec& spec,
                            const std::string& output_path, RunObserver* observer, int threads, const FileRunOptions& fo) {
  if (threads > 0) omp_set_num_threads(threads);
  const FinalState parent = read_final_state(parent_file);
  if (parent.state.empty()) throw std::runtime_error(parent_file + " holds no final state to continue from");
  RunOptions ro;
  // Which parent state it goes on from is part of what a checkpoint must match: the same spec
  // continued from another parent is another run.
  json key = json::parse(resume_key(spec.resolved));
  key["continues"] = {{"state_crc32", crc32_of(parent.state.data(), parent.state.size())},
                      {"state_bytes", parent.state.size()}};
  ro.spec = key.dump();
  ro.checkpoint_seconds = spec.config.output.checkpoint_interval;
  const StateSummary end = summarize_state(spec.config, parent.state);
  RunOptions::Parent p{std::filesystem::path(parent_file).filename().string(), parent_job, end.steps, end.time};
  ro.parent = &p;
  RunOutcome o;
  // A continuation stopped part-way resumes like any run (its checkpoint is of its own spec).
  if (fo.fresh || !try_resume(spec, output_path, observer, ro, fo, o)) {
    const std::unique_ptr<Model> model = make_model(spec.config);
    ResultWriter writer(output_path);
    ro.start_state = &parent.state;
    o = run_simulation(*model, &writer, observer, ro);
  }
  if (o.status != RunStatus::Suspended) write_sidecar(output_path, o);
  return o;
}

}  // namespace colony::api
