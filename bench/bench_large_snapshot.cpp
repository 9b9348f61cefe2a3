// bench_large_snapshot: a snapshot of a colony of N cells (default 1e7), written and drawn,
// without growing one for an hour. A radial colony is laid out as the engine leaves one: rods
// packed in a disc of the radius N cells fill (area fraction 0.9), frozen inside 0.9 R, in
// lineage sectors; its nutrient grid (1 um, c0) spans the disc. Then, timed apart:
//   write   ResultWriter::append_cells (blocks of ResultWriter::kCellBlock cells, shuffled and
//           deflated chunks) + append_nutrient + flush, as a run's snapshot is written: the
//           raw rate (MB/s of the arrays it holds), the file's size, and the peak resident
//           memory it added over the colony's own arrays (VmHWM before and after);
//   read    results::ResultFile::snapshot, what `colony render` and colonyd's pictures read;
//   draw    results::render to PNG (--png FILE keeps it).
// One JSON line on stdout.
//
//   bench_large_snapshot [--cells 10000000] [--out /tmp/large_snapshot.h5] [--png FILE] [--width 1000]
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/run_spec.hpp"
#include "bench/peak_memory.hpp"
#include "engine/core/rng.hpp"
#include "engine/core/support.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/nutrient/nutrient_field.hpp"
#include "engine/output/h5_writer.hpp"
#include "results/picture.hpp"
#include "results/snapshot.hpp"

namespace {

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr, "bench_large_snapshot: %s\nusage: bench_large_snapshot [--cells N] [--out FILE.h5] [--png FILE] [--width PX]\n",
               why.c_str());
  std::exit(2);
}

// VmHWM of this process, MiB (peak_rss_mib is the same figure through getrusage).
double hwm_mib() { return colony::bench::peak_rss_mib(); }

}  // namespace

int main(int argc, char** argv) {
  using namespace colony;
  double cells = 1e7;
  int width = 1000;
  std::string out = "/tmp/large_snapshot.h5", png;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    if (a == "--cells") cells = std::atof(value().c_str());
    else if (a == "--out") out = value();
    else if (a == "--png") png = value();
    else if (a == "--width") width = std::atoi(value().c_str());
    else usage("unknown option " + a);
  }
  if (!(cells >= 1 && cells <= 5e7)) usage("--cells must be in [1, 5e7]");
  const std::size_t n = static_cast<std::size_t>(cells);

  const nlohmann::json spec = {{"scene", "radial2d"}, {"seed", 1}, {"stop", {{"cells", n}}}};
  const RunConfig cfg = api::resolve_spec(spec).config;
  const PhysicsParams& p = cfg.physics;
  const double d = p.diameter, l = 0.75 * p.l_max();
  const double area = d * (l - d) + 0.25 * std::numbers::pi * d * d;
  const double R = std::sqrt(static_cast<double>(n) * area / (0.9 * std::numbers::pi));

  // The colony: rods on rings of spacing d / 0.9^(1/2), tangential but for a jitter, in
  // sectors of lineage.
  std::vector<double> x(n), y(n), ux(n), uy(n), len(n, l);
  std::vector<std::int64_t> id(n), lineage(n);
  std::vector<std::uint8_t> frozen(n);
  {
    const double dr = d / std::sqrt(0.9) * (area / (d * l));
    std::size_t k = 0;
    for (double r = 0.5 * dr; k < n; r += dr) {
      const std::size_t on_ring = std::max<std::size_t>(1, static_cast<std::size_t>(2 * std::numbers::pi * r / l));
      for (std::size_t j = 0; j < on_ring && k < n; ++j, ++k) {
        const double th = 2 * std::numbers::pi * (static_cast<double>(j) + 0.5) / static_cast<double>(on_ring);
        const double tilt = 0.3 * random_symmetric(1, RngStream::InitialState, k);
        x[k] = r * std::cos(th);
        y[k] = r * std::sin(th);
        ux[k] = -std::sin(th + tilt);
        uy[k] = std::cos(th + tilt);
        id[k] = static_cast<std::int64_t>(k);
        lineage[k] = (static_cast<std::int64_t>(std::floor((th + 0.2 * std::sin(r / 40)) * 24 / (2 * std::numbers::pi))) % 24 + 24) % 24;
        frozen[k] = r < 0.9 * R ? 1 : 0;
      }
    }
  }
  NutrientField field;
  const double half = R + cfg.numerics.nutrient_ahead;
  const int nodes = 2 * static_cast<int>(std::ceil(half / cfg.numerics.grid_spacing));
  field.init_box(-0.5 * nodes * cfg.numerics.grid_spacing, -0.5 * nodes * cfg.numerics.grid_spacing, nodes, nodes,
                 cfg.numerics.grid_spacing, p.c0, p.D);
  const double before = hwm_mib();

  // Write.
  const double t0 = wall_seconds();
  {
    ResultWriter w(out);
    w.write_metadata(cfg, 0.0);
    w.append_cells(0, 10.0, n, 2, 0.0, [&](std::size_t b, std::size_t e, ResultWriter::CellBlock& blk) {
      blk.x.assign(x.begin() + b, x.begin() + e);
      blk.y.assign(y.begin() + b, y.begin() + e);
      blk.ux.assign(ux.begin() + b, ux.begin() + e);
      blk.uy.assign(uy.begin() + b, uy.begin() + e);
      blk.length.assign(len.begin() + b, len.begin() + e);
      blk.id.assign(id.begin() + b, id.begin() + e);
      blk.lineage.assign(lineage.begin() + b, lineage.begin() + e);
      blk.frozen.assign(frozen.begin() + b, frozen.begin() + e);
      blk.nutrient.resize(e - b);
      blk.growth_rate.resize(e - b);
      for (std::size_t i = b; i < e; ++i) {
        const double r = std::hypot(x[i], y[i]);
        blk.nutrient[i - b] = std::exp(-(R - r) / 20);
        blk.growth_rate[i - b] = frozen[i] ? 0.0 : p.phi * p.monod(blk.nutrient[i - b]);
      }
    });
    const double t_cells = wall_seconds();
    w.append_nutrient(0, 10.0, field);
    w.flush();
    const double t1 = wall_seconds();
    w.set_status("successful", "bench_large_snapshot");
    w.commit();
    const double raw_cells = static_cast<double>(n) * (2 * 8 + 2 * 8 + 8 + 8 + 8 + 1 + 8 + 8);
    const double raw_field = static_cast<double>(field.values().size()) * 8;
    std::ifstream f(out, std::ios::binary | std::ios::ate);
    const double file_mb = static_cast<double>(f.tellg()) / 1e6;
    const double after_write = hwm_mib();

    // Read and draw.
    const double t2 = wall_seconds();
    results::ResultFile rf(out);
    const results::Snapshot s = rf.snapshot(0);
    const double t3 = wall_seconds();
    results::PictureOptions opt;
    opt.width = width;
    opt.color = results::ColorBy::Lineage;
    const std::string image = results::render(rf.info(), s, opt, results::ImageFormat::Png);
    const double t4 = wall_seconds();
    if (!png.empty()) std::ofstream(png, std::ios::binary) << image;
    nlohmann::json r = {{"cells", n},
                        {"radius_um", R},
                        {"nutrient_nodes", field.values().size()},
                        {"write_cells_seconds", t_cells - t0},
                        {"write_cells_mb_per_s", raw_cells / 1e6 / (t_cells - t0)},
                        {"write_nutrient_seconds", t1 - t_cells},
                        {"write_seconds", t1 - t0},
                        {"raw_mb", (raw_cells + raw_field) / 1e6},
                        {"file_mb", file_mb},
                        {"peak_mib_before_write", before},
                        {"peak_mib_after_write", after_write},
                        {"read_seconds", t3 - t2},
                        {"draw_seconds", t4 - t3},
                        {"png_bytes", image.size()},
                        {"peak_mib_after_draw", hwm_mib()},
                        {"threads", omp_get_max_threads()}};
    std::printf("%s\n", r.dump().c_str());
  }
  return 0;
}
