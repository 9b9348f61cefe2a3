// colony: the command-line runner.
//   colony run SPEC.json -o OUT.h5 [--threads N] [--quiet] [--fresh]
//                                   resumes from OUT.h5's checkpoint when there is one of SPEC
//   colony continue OUT.h5 --stop JSON [-o NEW.h5]   goes on from where OUT.h5 ended
//   colony sweep SWEEP.json --out DIR [--threads N] [--fresh]   every run of a sweep, one after
//                                   another, and its summary; the same command goes on after a stop
//   colony validate SPEC.json       prints the resolved spec
//   colony validate --jsonl         one spec per line of stdin, one verdict per line of stdout
//   colony schema [--scene NAME]    prints the JSON Schema of the run spec
//   colony render OUT.h5 [--frame N] [--color C] [--width PX] [--no-field] -o PIC.png|PIC.svg
//   colony render OUT.h5 --movie [--fps F] [--color C] -o MOVIE.png|MOVIE.mp4
//   colony xdmf OUT.h5 [-o OUT.xmf]  the ParaView sidecar (colony run writes it beside OUT.h5)
// Exit codes: 0 success, 2 bad input (message on stderr, no output file), 3 unstable run (file
// written, status recorded in it), 4 cancelled, 5 stopped at a safety limit (--max-cells,
// --max-wall-seconds; file written, the limit named in its status), 6 suspended by SIGINT or
// SIGTERM (a checkpoint taken, no result yet: the same command resumes), 1 any other failure.
// colony sweep: 0 every run successful, 7 some run did not succeed (the summary says which), 6
// suspended, 2 bad input.
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <fcntl.h>
#include <unistd.h>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <iostream>
#include <sstream>
#include <string>

#include "api/job.hpp"
#include "api/json_input.hpp"
#include "api/run_spec.hpp"
#include "api/runner.hpp"
#include "api/sweep.hpp"
#include "engine/scenes/measurements.hpp"
#include "results/movie.hpp"
#include "results/picture.hpp"
#include "results/snapshot.hpp"
#include "results/xdmf.hpp"
#include "validation/chart.hpp"

namespace {

int usage(const char* msg = nullptr) {
  if (msg) std::cerr << "colony: " << msg << "\n";
  std::cerr << "usage: colony run SPEC.json -o OUT.h5 [--threads N] [--quiet] [--fresh] [--max-cells N] [--max-wall-seconds S]\n"
               "                     [--max-result-bytes N] [--report FILE]  (every event as a JSON line appended to FILE)\n"
               "                     resumes from the checkpoint of an interrupted run of SPEC to OUT.h5 (--fresh: start over)\n"
               "       colony continue OUT.h5 --stop JSON [-o NEW.h5] [--threads N] [--quiet]\n"
               "                     a new run from where OUT.h5 ended, to the new stop (e.g. '{\"time\": 10}')\n"
               "       colony sweep SWEEP.json --out DIR [--threads N] [--fresh] [--quiet] | --dry-run\n"
               "                     every run of the sweep into DIR/runs/, then DIR/summary.csv, summary.json,\n"
               "                     aggregate.csv and chart.svg; the same command goes on after a stop\n"
               "       colony validate SPEC.json | --jsonl\n"
               "       colony schema [--scene NAME]\n"
               "       colony spec-doc                 the run spec reference (docs/SPEC.md)\n"
               "       colony render OUT.h5 [--frame N] [--color growth|nutrient|orientation|frozen|lineage]\n"
               "                     [--width PX] [--no-field] -o PIC.png|PIC.svg\n"
               "       colony render OUT.h5 --movie [--fps F] [--color C] [--width PX] -o MOVIE.png|MOVIE.mp4\n"
               "       colony xdmf OUT.h5 [-o OUT.xmf]  the XDMF sidecar ParaView opens (run writes it too)\n";
  return 2;
}

bool read_file(const std::string& path, std::string& out) {
  if (path == "-") {
    std::stringstream s;
    s << std::cin.rdbuf();
    out = s.str();
    return true;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::stringstream s;
  s << in.rdbuf();
  out = s.str();
  return true;
}

std::string hms(double s) {
  if (s < 0) return "?";
  char buf[32];
  const long t = std::lround(s);
  std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  return buf;
}

// Set by SIGINT and SIGTERM: the run takes a checkpoint and stops (exit 6); the same command resumes.
std::atomic<bool> g_suspend{false};
extern "C" void on_stop_signal(int) { g_suspend.store(true); }

class StderrProgress : public colony::RunObserver {
 public:
  explicit StderrProgress(bool quiet) : quiet_(quiet) {}
  void on_progress(const colony::Progress& p) override {
    if (quiet_) return;
    std::fprintf(stderr, "[%5.1f%%] t = %.4g h  cells = %lld  steps = %lld  wall = %s  eta = %s\n",
                 100 * p.fraction, p.time, static_cast<long long>(p.cells),
                 static_cast<long long>(p.step), hms(p.wall_seconds).c_str(), hms(p.eta_seconds).c_str());
  }
  bool suspend_requested() override { return g_suspend.load(); }

 private:
  bool quiet_;
};

void catch_stop_signals() {
  struct sigaction sa{};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

// colony run --report FILE: every event of the run as one JSON line appended to FILE, for a
// daemon that follows a run it does not host (colonyd --executor slurm reads it over the
// shared filesystem). Each line is written whole with one write() on an O_APPEND descriptor;
// a reader takes only lines that end in a newline.
class LineReporter : public colony::api::JobReporter {
 public:
  explicit LineReporter(const std::string& path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error("cannot open the report file " + path + ": " + std::strerror(errno));
  }
  ~LineReporter() override {
    if (fd_ >= 0) ::close(fd_);
  }
  void line(nlohmann::json j, const char* event, bool sync = false) {
    j["event"] = event;
    const std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
    if (::write(fd_, text.data(), text.size()) != static_cast<ssize_t>(text.size()))
      std::fprintf(stderr, "colony: cannot write the report file: %s\n", std::strerror(errno));
    if (sync) ::fdatasync(fd_);
  }
  void progress(const nlohmann::json& p) override { line({{"progress", p}}, "progress"); }
  void metrics(const nlohmann::json& m) override { line({{"sample", m}}, "metrics"); }
  void snapshot(const std::string& file) override { line({{"file", file}}, "snapshot"); }
  bool suspend_requested() override { return g_suspend.load(); }
  void checkpoint(const nlohmann::json& c) override { line({{"checkpoint", c}}, "checkpoint", true); }
  void resumed(const nlohmann::json& c, const std::vector<nlohmann::json>& samples, const std::string& file, int frames) override {
    line({{"checkpoint", c}, {"samples", samples}, {"file", file}, {"frames", frames}}, "resumed", true);
  }
  void note(const std::string& n) override {
    std::fprintf(stderr, "colony: %s\n", n.c_str());
    line({{"note", n}}, "note");
  }

 private:
  int fd_ = -1;
};

int report(const colony::RunOutcome& o, const std::string& out_path) {
  if (o.status == colony::RunStatus::Suspended) {
    std::fprintf(stderr, "suspended: %s; the same command resumes (checkpoint in %s)\n", o.message.c_str(),
                 colony::ResultWriter::work_dir(out_path).c_str());
    return 6;
  }
  std::fprintf(stderr, "%s: %s (t = %.6g h, %lld cells, %lld steps, %.2f s%s) -> %s\n",
               colony::status_name(o.status), o.message.c_str(), o.time,
               static_cast<long long>(o.cells), static_cast<long long>(o.steps),
               o.wall_seconds, o.attempt > 1 ? (", attempt " + std::to_string(o.attempt)).c_str() : "",
               out_path.c_str());
  if (o.status == colony::RunStatus::Unstable) return 3;
  if (o.status == colony::RunStatus::Cancelled) return 4;
  if (o.status == colony::RunStatus::LimitReached) return 5;
  return 0;
}

colony::api::ResolvedSpec load(const std::string& path, const colony::RunLimits& limits = colony::RunLimits{}) {
  std::string text;
  if (!read_file(path, text)) throw colony::api::SpecError("", "cannot read " + path);
  return colony::api::resolve_spec_text(text, std::nullopt, limits);
}

// One verdict per input line: {"valid": true} or {"valid": false, "field", "reason", "rule"}.
// For checking many specs against the JSON Schema in one process (tests/api/schema_agreement.py).
int validate_lines() {
  std::string line;
  while (std::getline(std::cin, line)) {
    nlohmann::json out;
    try {
      colony::api::resolve_spec_text(line);
      out = {{"valid", true}};
    } catch (const colony::api::SpecError& e) {
      out = {{"valid", false}, {"field", e.path()}, {"reason", e.reason()}, {"rule", e.rule()}};
    }
    std::cout << out.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  }
  return 0;
}

bool parse_number(const char* v, double lo, double hi, double& out) {
  char* end = nullptr;
  const double x = std::strtod(v, &end);
  if (!*v || *end || !(x >= lo && x <= hi)) return false;
  out = x;
  return true;
}

// colony render: a picture of one frame, or a movie of all.
int render(int argc, char** argv) {
  std::string in, out;
  int frame = -1, width = 900;
  double fps = 8;
  bool movie = false, field = true;
  colony::results::ColorBy color = colony::results::ColorBy::Growth;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    double x = 0;
    if ((a == "-o" || a == "--output") && i + 1 < argc) out = argv[++i];
    else if (a == "--frame" && i + 1 < argc) {
      if (!parse_number(argv[++i], -1, 1e9, x) || x != std::floor(x)) return usage("--frame must be a frame number (-1: the last)");
      frame = static_cast<int>(x);
    } else if (a == "--color" && i + 1 < argc) {
      if (!colony::results::parse_color(argv[++i], color))
        return usage("--color must be growth, nutrient, orientation, frozen or lineage");
    } else if (a == "--width" && i + 1 < argc) {
      if (!parse_number(argv[++i], 200, 4000, x) || x != std::floor(x)) return usage("--width must be an integer from 200 to 4000 (pixels)");
      width = static_cast<int>(x);
    } else if (a == "--fps" && i + 1 < argc) {
      if (!parse_number(argv[++i], 0.1, 120, x)) return usage("--fps must be a number from 0.1 to 120");
      fps = x;
    } else if (a == "--movie") movie = true;
    else if (a == "--no-field") field = false;
    else if (in.empty() && !a.empty() && a[0] != '-') in = a;
    else return usage(("unknown argument " + a).c_str());
  }
  if (in.empty()) return usage("render needs a result file");
  if (out.empty()) return usage("render needs -o OUT.png (or .svg; a movie: .png or .mp4)");
  std::unique_ptr<colony::results::ResultFile> file;
  try {
    file = std::make_unique<colony::results::ResultFile>(in);
  } catch (const std::exception& e) {
    std::cerr << "colony: cannot read " << in << " as a result file: " << e.what() << "\n";
    return 2;
  }
  const int n = file->frames();
  if (n == 0) {
    std::cerr << "colony: " << in << " has no snapshots\n";
    return 2;
  }
  colony::results::PictureOptions opt;
  opt.color = color;
  opt.width = width;
  opt.field = field;
  if (movie) {
    colony::results::MovieOptions mo;
    mo.picture = opt;
    mo.fps = fps;
    const auto ext = std::filesystem::path(out).extension().string();
    if (ext != ".png" && ext != ".apng" && ext != ".mp4") return usage("a movie is written as .png (animated PNG) or .mp4");
    if (ext == ".mp4" && !colony::results::have_ffmpeg()) {
      std::cerr << "colony: an .mp4 needs ffmpeg on PATH (Debian: apt install ffmpeg); -o MOVIE.png writes an animated PNG\n";
      return 2;
    }
    colony::results::write_movie(*file, mo, out, [](int k, int total) {
      std::fprintf(stderr, "\rframe %d of %d", k, total);
    });
    std::fprintf(stderr, "\n%d frames -> %s\n", n, out.c_str());
    return 0;
  }
  if (frame < 0) frame = n - 1;
  if (frame >= n) {
    std::cerr << "colony: --frame " << frame << " does not exist: " << in << " has frames 0 to " << n - 1 << "\n";
    return 2;
  }
  const auto ext = std::filesystem::path(out).extension().string();
  if (ext != ".png" && ext != ".svg") return usage("-o must end in .png or .svg");
  const std::string bytes = colony::results::render(file->info(), file->snapshot(frame), opt,
                                                    ext == ".svg" ? colony::results::ImageFormat::Svg
                                                                  : colony::results::ImageFormat::Png);
  const std::string tmp = out + ".tmp";
  {
    std::ofstream o(tmp, std::ios::binary);
    o.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!o) throw std::runtime_error("cannot write " + out);
  }
  std::filesystem::rename(tmp, out);
  std::fprintf(stderr, "frame %d (t = %.4g h, %zu cells) -> %s\n", frame, file->times()[static_cast<std::size_t>(frame)],
               file->snapshot(frame).cells(), out.c_str());
  return 0;
}

// OUT.h5 -> OUT.xmf beside it.
std::string sidecar_path(const std::string& h5) {
  std::filesystem::path p(h5);
  p.replace_extension(".xmf");
  return p.string();
}

int xdmf(int argc, char** argv) {
  std::string in, out;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "-o" || a == "--output") && i + 1 < argc) out = argv[++i];
    else if (in.empty() && !a.empty() && a[0] != '-') in = a;
    else return usage(("unknown argument " + a).c_str());
  }
  if (in.empty()) return usage("xdmf needs a result file");
  if (out.empty()) out = sidecar_path(in);
  try {
    colony::results::ResultFile check(in);
  } catch (const std::exception& e) {
    std::cerr << "colony: cannot read " << in << " as a result file: " << e.what() << "\n";
    return 2;
  }
  // The XML names the HDF5 file relative to the sidecar's folder.
  const auto rel = std::filesystem::relative(std::filesystem::absolute(in), std::filesystem::absolute(out).parent_path());
  colony::results::write_xdmf(in, out, rel.string());
  std::fprintf(stderr, "%s -> %s\n", in.c_str(), out.c_str());
  return 0;
}

void write_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp, std::ios::binary);
    o << text;
    if (!o) throw std::runtime_error("cannot write " + path);
  }
  std::filesystem::rename(tmp, path);
}

// The chart of a sweep: an observable's mean over seeds (error bars: standard error) against
// the first axis, one line per value of the second. Log-log when the axis spans a decade or
// more and every value is positive, with the power law fitted to each line (its exponent).
void write_sweep_chart(const nlohmann::json& summary, const std::string& path) {
  const auto names = summary["sweep"]["observables"].get<std::vector<std::string>>();
  const auto& axes = summary["sweep"]["axes"];
  if (axes.empty() || names.empty()) return;
  const std::string x_field = axes[0]["field"].get<std::string>();
  std::string obs = names[0];
  for (const char* pref : {"front_speed", "roughness"})
    if (std::find(names.begin(), names.end(), pref) != names.end()) { obs = pref; break; }
  double lo = 1e300, hi = -1e300;
  for (const auto& v : axes[0]["values"]) {
    if (!v.is_number()) return;  // a chart needs numbers along x
    lo = std::min(lo, v.get<double>());
    hi = std::max(hi, v.get<double>());
  }
  std::map<std::string, colony::validation::Series> lines;
  std::vector<std::string> order;
  bool positive = lo > 0;
  for (const auto& p : summary["points"]) {
    std::string key;
    if (axes.size() > 1) key = axes[1]["field"].get<std::string>() + " = " + p["axes"][axes[1]["field"].get<std::string>()].dump();
    if (!lines.count(key)) { lines[key].name = key.empty() ? obs : key; order.push_back(key); }
    const auto& a = p["observables"][obs];
    if (!a["mean"].is_number()) continue;
    auto& s = lines[key];
    s.x.push_back(p["axes"][x_field].get<double>());
    s.y.push_back(a["mean"].get<double>());
    s.yerr.push_back(a["se"].is_number() ? a["se"].get<double>() : 0.0);
    positive = positive && s.y.back() > 0;
  }
  const bool loglog = positive && hi / lo >= 9;
  const std::string unit = obs == "front_speed" ? " (um/h)" : obs == "roughness" ? " (um^2)" : obs == "wall_seconds" ? " (s)" : "";
  colony::validation::Chart chart("sweep: " + obs + " against " + x_field + " (mean over seeds, bars: standard error)",
                                  x_field, obs + unit, loglog, loglog);
  int colour = 0;
  for (const auto& k : order) {
    colony::validation::Series s = lines[k];
    s.colour = colour;
    chart.add(s);
    if (loglog && s.x.size() >= 2) {
      std::vector<double> lx, ly;
      for (std::size_t i = 0; i < s.x.size(); ++i) { lx.push_back(std::log(s.x[i])); ly.push_back(std::log(s.y[i])); }
      const colony::LinearFit f = colony::fit_line(lx, ly);
      char label[96];
      std::snprintf(label, sizeof label, "%sfit: exponent %.3f +- %.3f", k.empty() ? "" : (k + ", ").c_str(), f.slope, f.slope_error);
      colony::validation::Series fit{label, s.x, {}, {}, true, false, true};
      for (double x : s.x) fit.y.push_back(std::exp(f.intercept) * std::pow(x, f.slope));
      fit.colour = colour;
      chart.add(fit);
    }
    ++colour;
  }
  chart.write_svg(path);
}

// colony sweep: every run of a sweep into DIR/runs/NNNN.h5, one after another (each resumes
// from its own checkpoint after a stop), then the summary beside them.
int sweep(int argc, char** argv) {
  std::string spec_path, dir;
  int threads = 0;
  bool quiet = false, fresh = false, dry_run = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--out" || a == "-o") && i + 1 < argc) dir = argv[++i];
    else if (a == "--dry-run") dry_run = true;
    else if (a == "--threads" && i + 1 < argc) {
      double x = 0;
      if (!parse_number(argv[++i], 1, 1024, x) || x != std::floor(x)) return usage("--threads must be an integer from 1 to 1024");
      threads = static_cast<int>(x);
    } else if (a == "--quiet") quiet = true;
    else if (a == "--fresh") fresh = true;
    else if (spec_path.empty() && (a.empty() || a[0] != '-' || a == "-")) spec_path = a;
    else return usage(("unknown argument " + a).c_str());
  }
  if (spec_path.empty()) return usage("sweep needs a sweep spec file");
  if (dir.empty() && !dry_run) return usage("sweep needs --out DIR (or --dry-run)");
  std::string text;
  if (!read_file(spec_path, text)) throw colony::api::SpecError("", "cannot read " + spec_path);
  const colony::api::Sweep sw = colony::api::resolve_sweep_text(text);
  if (dry_run) {
    // The resolved sweep and every run's axis values and seed: what would run; nothing runs.
    nlohmann::json runs = nlohmann::json::array();
    for (const auto& c : sw.children) runs.push_back({{"index", c.index}, {"axes", c.axes}, {"seed", c.seed}});
    std::cout << nlohmann::json({{"resolved", sw.resolved}, {"runs", runs}}).dump(2) << "\n";
    return 0;
  }
  namespace fs = std::filesystem;
  const fs::path root(dir), runs = root / "runs";
  const std::string sweep_file = (root / "sweep.json").string();
  if (std::string old; !fresh && read_file(sweep_file, old)) {
    nlohmann::json was;
    try {
      was = nlohmann::json::parse(old).at("resolved");
    } catch (const std::exception&) {
    }
    if (was != sw.resolved) {
      std::cerr << "colony: " << dir << " holds another sweep (sweep.json differs); --fresh starts over there, or choose another --out\n";
      return 2;
    }
  }
  fs::create_directories(runs);
  write_atomically(sweep_file, nlohmann::json({{"given", sw.given}, {"resolved", sw.resolved}}).dump(2) + "\n");
  std::fprintf(stderr, "colony: sweep of %s: %d points x %d seeds = %zu runs -> %s\n", sw.scene.c_str(), sw.points, sw.seeds,
               sw.children.size(), dir.c_str());
  catch_stop_signals();
  std::vector<colony::api::ChildState> states(sw.children.size());
  auto write_summary = [&] {
    const nlohmann::json summary = colony::api::sweep_summary(sw, states);
    write_atomically((root / "summary.json").string(), summary.dump(2) + "\n");
    write_atomically((root / "summary.csv").string(), colony::api::summary_csv(summary));
    write_atomically((root / "aggregate.csv").string(), colony::api::aggregate_csv(summary));
    write_sweep_chart(summary, (root / "chart.svg").string());
  };
  int not_ok = 0;
  for (const auto& c : sw.children) {
    char name[32];
    std::snprintf(name, sizeof name, "%04d", c.index);
    const std::string out = (runs / (std::string(name) + ".h5")).string();
    write_atomically((runs / (std::string(name) + ".json")).string(), c.spec.given.dump(2) + "\n");
    auto& st = states[static_cast<std::size_t>(c.index)];
    st.result_file = out;
    // A finished run of this very spec is kept (the sweep goes on after a stop).
    if (!fresh && fs::exists(out)) {
      try {
        colony::results::H5File f(out);
        if (colony::api::resume_key(nlohmann::json::parse(f.string_dataset("/parameters/resolved_spec"))) ==
            colony::api::resume_key(c.spec.resolved)) {
          const std::string status = f.string_attr("/", "status");
          st.status = status == "successful" ? "successful" : "failed";
          if (st.status != "successful") ++not_ok;
          if (!quiet) std::fprintf(stderr, "colony: run %s (%s): done before, %s\n", name, c.axes.dump().c_str(), status.c_str());
          continue;
        }
      } catch (const std::exception&) {
      }
    }
    if (!quiet) std::fprintf(stderr, "colony: run %s of %zu: %s, seed %lld\n", name, sw.children.size(), c.axes.dump().c_str(),
                             static_cast<long long>(c.seed));
    StderrProgress progress(true);
    colony::api::FileRunOptions fo;
    fo.fresh = fresh;
    fo.refuse_other_spec = false;  // the sweep's own file name: an older checkpoint there is stale
    fo.note = [](const std::string& s) { std::fprintf(stderr, "colony: %s\n", s.c_str()); };
    const auto o = colony::api::run_to_file(c.spec, out, &progress, threads, fo);
    if (o.status == colony::RunStatus::Suspended) {
      write_summary();
      std::fprintf(stderr, "suspended: run %s has a checkpoint; the same command goes on from it\n", name);
      return 6;
    }
    st.status = o.status == colony::RunStatus::Successful ? "successful" : o.status == colony::RunStatus::Cancelled ? "dismissed" : "failed";
    if (st.status != "successful") ++not_ok;
    if (!quiet) std::fprintf(stderr, "colony: run %s: %s: %s (%.1f s)\n", name, colony::status_name(o.status), o.message.c_str(), o.wall_seconds);
    write_summary();
  }
  write_summary();
  std::fprintf(stderr, "colony: sweep done: %zu runs, %d not successful -> %s/summary.csv\n", sw.children.size(), not_ok, dir.c_str());
  return not_ok ? 7 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return usage();
  const std::string cmd = argv[1];
  try {
    if (cmd == "schema") {
      std::optional<std::string> scene;
      for (int i = 2; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--scene") && i + 1 < argc) scene = argv[++i];
        else return usage("unknown argument to schema");
      }
      std::cout << colony::api::json_schema(scene).dump(2) << "\n";
      return 0;
    }
    if (cmd == "render") return render(argc, argv);
    if (cmd == "xdmf") return xdmf(argc, argv);
    if (cmd == "sweep") return sweep(argc, argv);
    if (cmd == "spec-doc") {
      std::cout << colony::api::spec_reference_markdown();
      return 0;
    }
    if (cmd == "validate") {
      if (argc != 3) return usage();
      if (!std::strcmp(argv[2], "--jsonl")) return validate_lines();
      std::cout << load(argv[2]).resolved.dump(2) << "\n";
      return 0;
    }
    if (cmd == "run" || cmd == "continue") {
      const bool cont = cmd == "continue";
      std::string spec_path, out_path, stop_text, report_path, parent_job;
      int threads = 0;
      bool quiet = false, fresh = false;
      colony::RunLimits limits;
      limits.origin = "colony " + cmd + " --max-cells / --max-wall-seconds";
      for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if ((a == "-o" || a == "--output") && i + 1 < argc) out_path = argv[++i];
        else if (a == "--threads" && i + 1 < argc) {
          char* end = nullptr;
          const long t = std::strtol(argv[++i], &end, 10);
          if (!end || *end || t < 1 || t > 1024) return usage("--threads must be an integer from 1 to 1024");
          threads = static_cast<int>(t);
        } else if (a == "--max-cells" && i + 1 < argc) {
          double x = 0;
          if (!parse_number(argv[++i], 1, 1e9, x) || x != std::floor(x)) return usage("--max-cells must be an integer from 1 to 1e9");
          limits.cells = static_cast<std::int64_t>(x);
        } else if (a == "--max-wall-seconds" && i + 1 < argc) {
          double x = 0;
          if (!parse_number(argv[++i], 1e-3, 1e9, x)) return usage("--max-wall-seconds must be a number from 0.001 to 1e9");
          limits.wall_seconds = x;
        } else if (a == "--max-result-bytes" && i + 1 < argc) {
          double x = 0;
          if (!parse_number(argv[++i], 1 << 20, 1125899906842624.0, x) || x != std::floor(x))
            return usage("--max-result-bytes must be an integer from 1048576 to 2^50");
          limits.result_bytes = static_cast<std::int64_t>(x);
        } else if (cont && a == "--stop" && i + 1 < argc) stop_text = argv[++i];
        else if (cont && a == "--parent-job" && i + 1 < argc) parent_job = argv[++i];
        else if (a == "--report" && i + 1 < argc) report_path = argv[++i];
        else if (a == "--quiet") quiet = true;
        else if (a == "--fresh") fresh = true;
        else if (spec_path.empty() && (a.empty() || a[0] != '-' || a == "-")) spec_path = a;
        else return usage(("unknown argument " + a).c_str());
      }
      if (spec_path.empty()) return usage(cont ? "continue needs the result file to go on from" : "run needs a spec file");
      colony::api::ResolvedSpec spec;
      if (cont) {
        if (stop_text.empty()) return usage("continue needs --stop JSON, the new stop condition (e.g. '{\"time\": 10}')");
        nlohmann::json stop;
        try {
          stop = nlohmann::json::parse(stop_text);
        } catch (const std::exception& e) {
          std::cerr << "colony: bad spec: stop: --stop is not JSON (" << e.what() << ")\n";
          return 2;
        }
        if (out_path.empty()) {
          std::filesystem::path p(spec_path);
          out_path = (p.parent_path() / (p.stem().string() + ".continued.h5")).string();
        }
        if (std::filesystem::absolute(out_path) == std::filesystem::absolute(spec_path))
          return usage("continue writes a new file: -o must not be the parent file");
        try {
          spec = colony::api::continuation_spec(spec_path, stop, limits);
        } catch (const colony::api::SpecError&) {
          throw;
        } catch (const std::exception& e) {
          std::cerr << "colony: cannot continue " << spec_path << ": " << e.what() << "\n";
          return 2;
        }
      } else {
        if (out_path.empty()) return usage("run needs -o OUT.h5");
        spec = load(spec_path, limits);
      }
      catch_stop_signals();
      if (!report_path.empty()) {
        // As a daemon's worker runs it (api::run_job): the same file, the events as JSON lines.
        LineReporter rep(report_path);
        const char* job = std::getenv("SLURM_JOB_ID");
        const char* restart = std::getenv("SLURM_RESTART_COUNT");
        char host[256] = "";
        gethostname(host, sizeof host - 1);
        rep.line({{"pid", static_cast<long long>(getpid())}, {"host", host}, {"slurm_job", job ? job : ""},
                  {"slurm_restart_count", restart ? std::atoi(restart) : 0}}, "start", true);
        colony::api::JobOutcome o;
        try {
          o = cont ? colony::api::continue_job(spec_path, parent_job, spec, out_path, rep, threads)
                   : colony::api::run_job(spec, out_path, rep, threads);
        } catch (const std::exception& e) {
          rep.line({{"status", "error"}, {"message", e.what()}}, "end", true);
          throw;
        }
        rep.line({{"status", o.status}, {"message", o.message}, {"summary", o.summary}}, "end", true);
        if (!quiet) std::fprintf(stderr, "%s: %s -> %s\n", o.status.c_str(), o.message.c_str(), out_path.c_str());
        if (o.status == "suspended") return 6;
        if (o.status == "unstable") return 3;
        if (o.status == "cancelled") return 4;
        if (o.status == "limit_reached") return 5;
        return 0;
      }
      StderrProgress progress(quiet);
      colony::api::FileRunOptions fo;
      fo.fresh = fresh;
      fo.note = [](const std::string& s) { std::fprintf(stderr, "colony: %s\n", s.c_str()); };
      try {
        const auto o = cont ? colony::api::continue_to_file(spec_path, "", spec, out_path, &progress, threads, fo)
                            : colony::api::run_to_file(spec, out_path, &progress, threads, fo);
        return report(o, out_path);
      } catch (const colony::api::ResumeConflict& e) {
        std::cerr << "colony: " << e.what() << "\n";
        return 2;
      }
    }
    return usage(("unknown command " + cmd).c_str());
  } catch (const colony::api::SpecError& e) {
    std::cerr << "colony: bad spec: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "colony: error: " << e.what() << "\n";
    return 1;
  }
}
