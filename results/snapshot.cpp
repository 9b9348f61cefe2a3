#include "results/snapshot.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace colony::results {

namespace {

double scalar_or(const H5File& h, const std::string& name, double fallback) {
  if (!h.has(name)) return fallback;
  const auto v = h.doubles(name);
  return v.empty() ? fallback : v[0];
}

// The first n entries of a frame row (later columns of early frames are fill values).
template <class T, class U>
std::vector<T> first(const std::vector<U>& row, std::size_t n, std::size_t stride = 1, std::size_t k = 0) {
  std::vector<T> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<T>(row[stride * i + k]);
  return out;
}

}  // namespace

ResultFile::ResultFile(const std::string& path) : h_(path) {
  if (h_.has_attr("/", "colony_format")) info_.format = static_cast<int>(h_.double_attr("/", "colony_format").at(0));
  if (h_.has_attr("/", "status")) info_.status = h_.string_attr("/", "status");
  const nlohmann::json spec = nlohmann::json::parse(h_.string_dataset("/parameters/resolved_spec"));
  info_.scene = spec.value("scene", "strip2d");
  const nlohmann::json& p = spec["params"];
  info_.diameter = scalar_or(h_, "/parameters/cell_diameter", p.value("diameter", 1.0));
  info_.c0 = scalar_or(h_, "/parameters/reference_nutrient", p.value("c0", 1.0));
  info_.max_growth = scalar_or(h_, "/parameters/max_growth_rate", 0.0);
  if (info_.scene == "strip2d") info_.width = p.value("width", 0.0);
  const bool continuum = info_.scene.rfind("continuum1d", 0) == 0;
  info_.dimension = continuum ? 0 : info_.scene == "agents1d" ? 1 : 2;
  const std::string clock = continuum ? "/fields/c" : "/particles/cells/length";
  if (h_.has(clock + "/time")) {
    times_ = h_.doubles(clock + "/time");
    for (double s : h_.doubles(clock + "/step")) steps_.push_back(static_cast<std::int64_t>(s));
  }
}

std::vector<double> ResultFile::series_time(const std::string& name) const {
  const std::string t = "/observables/" + name + "/time";
  return h_.has(t) ? h_.doubles(t) : std::vector<double>{};
}

std::vector<double> ResultFile::series(const std::string& name) const {
  const std::string v = "/observables/" + name + "/value";
  return h_.has(v) ? h_.doubles(v) : std::vector<double>{};
}

Snapshot ResultFile::snapshot(int frame) const {
  if (frame < 0 || frame >= frames())
    throw std::out_of_range("frame " + std::to_string(frame) + " does not exist (the file has " +
                            std::to_string(frames()) + " frames)");
  const std::size_t f = static_cast<std::size_t>(frame);
  Snapshot s;
  s.index = frame;
  s.time = times_[f];
  s.step = steps_[f];
  if (info_.dimension > 0) {
    const std::string g = "/particles/cells/";
    const auto ids = h_.int_frame(g + "id/value", f);
    std::size_t n = 0;
    while (n < ids.size() && ids[n] >= 0) ++n;  // the fill value -1 marks unused slots
    s.id = first<std::int64_t>(ids, n);
    s.length = first<double>(h_.frame(g + "length/value", f), n);
    s.frozen = first<std::uint8_t>(h_.int_frame(g + "frozen/value", f), n);
    const auto pos = h_.frame(g + "position/value", f);
    const std::size_t D = n > 0 ? pos.size() / ids.size() : static_cast<std::size_t>(info_.dimension);
    s.x = first<double>(pos, n, D, 0);
    if (D == 2) {
      s.y = first<double>(pos, n, 2, 1);
      const auto ori = h_.frame(g + "orientation/value", f);
      s.ux = first<double>(ori, n, 2, 0);
      s.uy = first<double>(ori, n, 2, 1);
    } else {
      s.ux.assign(n, 1.0);
      s.uy.assign(n, 0.0);
    }
    if (h_.has(g + "nutrient/value")) s.nutrient = first<double>(h_.frame(g + "nutrient/value", f), n);
    if (h_.has(g + "growth_rate/value")) s.growth_rate = first<double>(h_.frame(g + "growth_rate/value", f), n);
    if (h_.has(g + "lineage/value")) s.lineage = first<std::int64_t>(h_.int_frame(g + "lineage/value", f), n);
  }
  if (info_.dimension == 2) {
    Field2D& fd = s.field;
    if (h_.has("/fields/nutrient/value")) {
      // colony_format 2: one (frame, ny, nx) element, each frame's window in shape and origin.
      const std::size_t fields = h_.dims("/fields/nutrient/value").at(0);
      if (f < fields) {
        const auto shape = h_.int_frame("/fields/nutrient/shape/value", f);
        const auto origin = h_.frame("/fields/nutrient/origin/value", f);
        const auto all = h_.frame("/fields/nutrient/value", f);
        const auto dims = h_.dims("/fields/nutrient/value");
        fd.ny = static_cast<int>(shape.at(0));
        fd.nx = static_cast<int>(shape.at(1));
        fd.x0 = origin.at(0);
        fd.y0 = origin.at(1);
        fd.spacing = h_.doubles("/fields/nutrient/spacing").at(0);
        fd.c.resize(static_cast<std::size_t>(fd.nx) * fd.ny);
        for (int j = 0; j < fd.ny; ++j)
          for (int i = 0; i < fd.nx; ++i) fd.c[j * fd.nx + i] = all[j * dims[2] + i];
      }
    } else {
      char name[32];
      std::snprintf(name, sizeof name, "%06zu", f);
      const std::string frame_name = std::string("/fields/nutrient/frames/") + name;
      if (h_.has(frame_name)) {
        const auto dims = h_.dims(frame_name);
        fd.ny = static_cast<int>(dims.at(0));
        fd.nx = static_cast<int>(dims.at(1));
        const auto origin = h_.double_attr(frame_name, "origin");
        fd.x0 = origin.at(0);
        fd.y0 = origin.at(1);
        fd.spacing = h_.double_attr(frame_name, "spacing").at(0);
        fd.c = h_.doubles(frame_name);
      }
    }
  } else {
    for (const char* name : {"c", "rho", "v", "p"}) {
      const std::string g = std::string("/fields/") + name;
      if (!h_.has(g + "/value")) continue;
      // 1D fields are written with each snapshot: the same frame numbering as the cells.
      const auto t = h_.doubles(g + "/time");
      std::size_t k = 0;
      while (k + 1 < t.size() && t[k] < s.time) ++k;
      if (t.empty() || t[k] != s.time) continue;
      Profile1D pr;
      pr.spacing = h_.has(g + "/spacing") ? h_.doubles(g + "/spacing").at(0) : h_.double_attr(g, "spacing").at(0);
      pr.v = h_.frame(g + "/value", k);
      while (!pr.v.empty() && std::isnan(pr.v.back())) pr.v.pop_back();  // padding of a shorter frame
      s.profiles[name] = std::move(pr);
    }
  }
  return s;
}

}  // namespace colony::results
