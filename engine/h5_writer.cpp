#include "engine/h5_writer.hpp"

#include <hdf5.h>
#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace colony {

namespace {

// Why a write failed, where the system said (HDF5's file driver leaves write()'s errno): a full
// disk must read as one, not as an internal error.
[[noreturn]] void fail(const char* what) {
  const int e = errno;
  std::string why = std::string("HDF5: ") + what + " failed";
  if (e == ENOSPC || e == EDQUOT || e == EFBIG || e == EIO) why += std::string(" (") + std::strerror(e) + ")";
  throw std::runtime_error(why);
}
void check(herr_t r, const char* what) {
  if (r < 0) fail(what);
}
hid_t checked(hid_t id, const char* what) {
  if (id < 0) fail(what);
  return id;
}

hid_t untimed(hid_t cls) {
  hid_t p = checked(H5Pcreate(cls), "H5Pcreate");
  check(H5Pset_obj_track_times(p, false), "H5Pset_obj_track_times");
  return p;
}

hid_t make_group(hid_t loc, const std::string& name) {
  if (H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0)
    return checked(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), "H5Gopen2");
  hid_t lcpl = checked(H5Pcreate(H5P_LINK_CREATE), "H5Pcreate");
  H5Pset_create_intermediate_group(lcpl, 1);
  hid_t gcpl = untimed(H5P_GROUP_CREATE);
  hid_t g = checked(H5Gcreate2(loc, name.c_str(), lcpl, gcpl, H5P_DEFAULT), "H5Gcreate2");
  H5Pclose(gcpl);
  H5Pclose(lcpl);
  return g;
}

void write_string_attr(hid_t loc, const char* name, const std::string& v) {
  if (H5Aexists(loc, name) > 0) H5Adelete(loc, name);
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, std::max<std::size_t>(v.size(), 1));
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  hid_t s = H5Screate(H5S_SCALAR);
  hid_t a = checked(H5Acreate2(loc, name, t, s, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2");
  check(H5Awrite(a, t, v.empty() ? "" : v.data()), "H5Awrite");
  H5Aclose(a); H5Sclose(s); H5Tclose(t);
}

template <class T>
void write_array_attr(hid_t loc, const char* name, hid_t type, const std::vector<T>& v) {
  hsize_t n = v.size();
  hid_t s = H5Screate_simple(1, &n, nullptr);
  hid_t a = checked(H5Acreate2(loc, name, type, s, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2");
  check(H5Awrite(a, type, v.data()), "H5Awrite");
  H5Aclose(a); H5Sclose(s);
}

void write_string_dataset(hid_t loc, const char* name, const std::string& v) {
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, std::max<std::size_t>(v.size(), 1));
  hid_t s = H5Screate(H5S_SCALAR);
  hid_t dcpl = untimed(H5P_DATASET_CREATE);
  hid_t d = checked(H5Dcreate2(loc, name, t, s, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
  check(H5Dwrite(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.empty() ? "" : v.data()), "H5Dwrite");
  H5Dclose(d); H5Pclose(dcpl); H5Sclose(s); H5Tclose(t);
}

template <class T>
void write_1d(hid_t loc, const char* name, hid_t type, const std::vector<T>& v) {
  hsize_t n = v.size();
  hid_t s = H5Screate_simple(1, &n, nullptr);
  hid_t dcpl = untimed(H5P_DATASET_CREATE);
  hid_t d = checked(H5Dcreate2(loc, name, type, s, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
  if (n > 0) check(H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "H5Dwrite");
  H5Dclose(d); H5Pclose(dcpl); H5Sclose(s);
}

// An extendible dataset: current extent `cur`, unlimited in every dimension but those `fixed`
// (bit k: dimension k stays at cur[k]), chunked, with a fill value.
hid_t make_extendible(hid_t loc, const char* name, hid_t type, int rank, const hsize_t* cur,
                      const hsize_t* chunk, const void* fill, unsigned fixed = 0) {
  hsize_t maxd[3];
  for (int k = 0; k < rank; ++k) maxd[k] = (fixed >> k) & 1u ? cur[k] : H5S_UNLIMITED;
  hid_t s = H5Screate_simple(rank, cur, maxd);
  hid_t dcpl = untimed(H5P_DATASET_CREATE);
  check(H5Pset_chunk(dcpl, rank, chunk), "H5Pset_chunk");
  if (fill) check(H5Pset_fill_value(dcpl, type, fill), "H5Pset_fill_value");
  hid_t d = checked(H5Dcreate2(loc, name, type, s, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
  H5Pclose(dcpl);
  H5Sclose(s);
  return d;
}

// H5MD units module, SI system: a time in h is "3600 s" (h is the hecto prefix there), a rate
// per hour carries the factor 1/3600.
constexpr const char* kHours = "3600 s";
std::string per_hour(const std::string& unit) {
  return "0.00027777777777777778" + (unit.empty() ? std::string() : " " + unit) + " s-1";
}
void set_unit(hid_t obj, const std::string& unit) {
  if (!unit.empty()) write_string_attr(obj, "unit", unit);
}

void append_scalar(hid_t d, hid_t type, hsize_t at, const void* v) {
  hsize_t n = at + 1;
  check(H5Dset_extent(d, &n), "H5Dset_extent");
  hid_t fs = H5Dget_space(d);
  hsize_t one = 1;
  H5Sselect_hyperslab(fs, H5S_SELECT_SET, &at, nullptr, &one, nullptr);
  hid_t ms = H5Screate_simple(1, &one, nullptr);
  check(H5Dwrite(d, type, ms, fs, H5P_DEFAULT, v), "H5Dwrite");
  H5Sclose(ms);
  H5Sclose(fs);
}

std::atomic<unsigned> tmp_counter{0};

}  // namespace

struct ResultWriter::Series {
  hid_t group = -1, step = -1, time = -1, value = -1;
  hid_t type = -1;
  int rank = 1;      // of value: 1 (frame), 2 (frame, cell), 3 (frame, cell, 2)
  hsize_t frames = 0;
  hsize_t width = 0;  // current extent along the cell dimension
};

ResultWriter::ResultWriter(std::string final_path) : final_path_(std::move(final_path)) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  tmp_path_ = final_path_ + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(tmp_counter++);
  hid_t fcpl = H5Pcreate(H5P_FILE_CREATE);
  // Strong close: H5Fclose closes every object still open in the file, so a write that failed
  // half-way (a full disk) cannot leave the file open in HDF5's tables, to be flushed again, and
  // crash, when the library shuts down at exit.
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fclose_degree(fapl, H5F_CLOSE_STRONG);
  file_ = H5Fcreate(tmp_path_.c_str(), H5F_ACC_TRUNC, fcpl, fapl);
  H5Pclose(fapl);
  H5Pclose(fcpl);
  if (file_ < 0) throw std::runtime_error("cannot create result file " + tmp_path_);
}

ResultWriter::~ResultWriter() {
  for (auto& [name, s] : series_) {
    H5Dclose(s->step); H5Dclose(s->time); H5Dclose(s->value); H5Gclose(s->group);
    delete s;
  }
  // Abandoned (an error, perhaps a full disk: ensure_space keeps room for this close's own
  // flush) or committed: closed, and an abandoned file removed. Nothing half-written was ever
  // under the final name. (Truncating the file first made HDF5 fail the close and keep the file
  // open until exit.)
  if (file_ >= 0) H5Fclose(static_cast<hid_t>(file_));
  if (!committed_) std::remove(tmp_path_.c_str());
}

void ResultWriter::write_metadata(const RunConfig& config, double period_x, int dimension,
                                  double edge_x, bool particles) {
  const hid_t f = static_cast<hid_t>(file_);
  hid_t h5md = make_group(f, "h5md");
  write_array_attr(h5md, "version", H5T_NATIVE_INT, std::vector<int>{1, 1});
  hid_t author = make_group(h5md, "author");
  write_string_attr(author, "name", config.output.author.empty() ? "unknown" : config.output.author);
  hid_t creator = make_group(h5md, "creator");
  write_string_attr(creator, "name", "colony");
  write_string_attr(creator, "version", COLONY_VERSION);
  hid_t units = make_group(h5md, "modules/units");
  write_array_attr(units, "version", H5T_NATIVE_INT, std::vector<int>{1, 0});
  write_string_attr(units, "system", "SI");
  H5Gclose(units); H5Gclose(creator); H5Gclose(author); H5Gclose(h5md);

  if (particles) {
    hid_t box = make_group(f, "particles/cells/box");
    {
      hid_t s = H5Screate(H5S_SCALAR);
      hid_t a = checked(H5Acreate2(box, "dimension", H5T_NATIVE_INT, s, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2");
      check(H5Awrite(a, H5T_NATIVE_INT, &dimension), "H5Awrite");
      H5Aclose(a); H5Sclose(s);
    }
    {
      // H5MD stores the boundary as a fixed-length string array.
      hid_t t = H5Tcopy(H5T_C_S1);
      H5Tset_size(t, 8);
      H5Tset_strpad(t, H5T_STR_NULLPAD);
      char buf[2][8] = {};
      const std::string first = period_x > 0 ? "periodic" : "none";
      std::memcpy(buf[0], first.data(), first.size());  // null-padded, "periodic" fills all 8
      std::memcpy(buf[1], "none", 4);
      hsize_t n = static_cast<hsize_t>(dimension);
      hid_t s = H5Screate_simple(1, &n, nullptr);
      hid_t a = checked(H5Acreate2(box, "boundary", t, s, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2");
      check(H5Awrite(a, t, buf), "H5Awrite");
      H5Aclose(a); H5Sclose(s); H5Tclose(t);
    }
    // Edges along a "none" dimension are placeholders (H5MD): the strip's width, else 0; the
    // 1D box's length.
    write_1d(box, "edges", H5T_NATIVE_DOUBLE,
             dimension == 1 ? std::vector<double>{edge_x} : std::vector<double>{period_x, 0.0});
    hid_t e = H5Dopen2(box, "edges", H5P_DEFAULT);
    set_unit(e, "um");
    H5Dclose(e);
    H5Gclose(box);
  }

  hid_t par = make_group(f, "parameters");
  write_string_dataset(par, "spec", config.spec_json);
  write_string_dataset(par, "resolved_spec", config.resolved_spec_json);
  write_string_attr(par, "scene", scene_name(config.scene));
  // What readers need without knowing the model: the cells' diameter, the nutrient far away,
  // and the largest growth rate (phi f(c0)), the natural top of a growth-rate colour scale.
  auto scalar = [&](const char* name, double v, const std::string& unit) {
    hid_t s = H5Screate(H5S_SCALAR);
    hid_t dcpl = untimed(H5P_DATASET_CREATE);
    hid_t d = checked(H5Dcreate2(par, name, H5T_NATIVE_DOUBLE, s, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
    check(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &v), "H5Dwrite");
    set_unit(d, unit);
    H5Dclose(d); H5Pclose(dcpl); H5Sclose(s);
  };
  scalar("cell_diameter", config.physics.diameter, "um");
  scalar("reference_nutrient", config.physics.c0, "");
  scalar("max_growth_rate", config.physics.phi * config.physics.monod(config.physics.c0), per_hour(""));
  H5Gclose(par);
  write_string_attr(f, "status", "running");
  write_array_attr(f, "colony_format", H5T_NATIVE_INT, std::vector<int>{2});
}

ResultWriter::Series& ResultWriter::series(const std::string& group, int rank, std::int64_t type,
                                           double fill, const char* unit, std::uint64_t components) {
  auto it = series_.find(group);
  if (it != series_.end()) return *it->second;
  auto* s = new Series;
  s->rank = rank;
  s->type = static_cast<hid_t>(type);
  s->group = make_group(static_cast<hid_t>(file_), group);
  const hsize_t zero = 0, chunk1 = 256;
  s->step = make_extendible(s->group, "step", H5T_NATIVE_INT64, 1, &zero, &chunk1, nullptr);
  s->time = make_extendible(s->group, "time", H5T_NATIVE_DOUBLE, 1, &zero, &chunk1, nullptr);
  set_unit(s->time, kHours);
  const hsize_t cur[3] = {0, 0, components};
  const hsize_t chunk[3] = {rank == 1 ? 256u : 1u, 4096, components};
  const unsigned fixed = rank == 3 ? 4u : 0u;  // (frame, cell, D): D stays
  if (s->type == H5T_NATIVE_INT64) {
    const std::int64_t f = static_cast<std::int64_t>(fill);
    s->value = make_extendible(s->group, "value", s->type, rank, cur, chunk, &f, fixed);
  } else if (s->type == H5T_NATIVE_INT32) {
    const std::int32_t f = static_cast<std::int32_t>(fill);
    s->value = make_extendible(s->group, "value", s->type, rank, cur, chunk, &f, fixed);
  } else if (s->type == H5T_NATIVE_UINT8) {
    const std::uint8_t f = static_cast<std::uint8_t>(fill);
    s->value = make_extendible(s->group, "value", s->type, rank, cur, chunk, &f, fixed);
  } else {
    s->value = make_extendible(s->group, "value", s->type, rank, cur, chunk, &fill, fixed);
  }
  set_unit(s->value, unit);
  series_[group] = s;
  return *s;
}

void ResultWriter::append_frame(Series& s, std::int64_t step, double time, const void* data,
                                std::size_t n, std::size_t components) {
  append_scalar(s.step, H5T_NATIVE_INT64, s.frames, &step);
  append_scalar(s.time, H5T_NATIVE_DOUBLE, s.frames, &time);
  if (s.rank == 1) {
    append_scalar(s.value, s.type, s.frames, data);
  } else {
    s.width = std::max<hsize_t>(s.width, n);
    hsize_t ext[3] = {s.frames + 1, s.width, components};
    check(H5Dset_extent(s.value, ext), "H5Dset_extent");
    if (n > 0) {
      hid_t fs = H5Dget_space(s.value);
      hsize_t start[3] = {s.frames, 0, 0}, count[3] = {1, n, components};
      H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
      hid_t ms = H5Screate_simple(s.rank, count, nullptr);
      check(H5Dwrite(s.value, s.type, ms, fs, H5P_DEFAULT, data), "H5Dwrite");
      H5Sclose(ms);
      H5Sclose(fs);
    }
  }
  ++s.frames;
}

void ResultWriter::append_observables(const Metrics& m) {
  ensure_space(13 * 3 * 2048);  // a new 256-sample chunk of every series
  auto put = [&](const char* name, double v, const std::string& unit) {
    Series& s = series(std::string("observables/") + name, 1, H5T_NATIVE_DOUBLE, 0.0, unit.c_str());
    append_frame(s, m.step, m.time, &v, 1, 1);
  };
  auto put_int = [&](const char* name, std::int64_t v) {
    Series& s = series(std::string("observables/") + name, 1, H5T_NATIVE_INT64, 0.0, "");
    append_frame(s, m.step, m.time, &v, 1, 1);
  };
  put_int("cells", m.cells);
  put_int("frozen_cells", m.frozen_cells);
  put("biomass", m.biomass, "um+2");
  put("nutrient_consumed", m.nutrient_consumed, "");  // c (the spec's units) x area
  put("front_position", m.front_position, "um");
  put("roughness", m.roughness, "um+2");
  put("width", m.width, "um");
  put("speed", m.speed, per_hour("um"));
  put("max_overlap", m.max_overlap, "");
  put("mean_overlap", m.mean_overlap, "");
  put("packing_fraction", m.packing_fraction, "");
  put("active_layer_width", m.active_layer_width, "um");
  put("dt", m.dt, kHours);
}

void ResultWriter::append_cells(std::int64_t step, double time, const Cells& c, double period_x, int dim,
                                const std::vector<double>& nutrient, const std::vector<double>& growth_rate) {
  const std::size_t n = c.size();
  const hsize_t D = static_cast<hsize_t>(dim);
  ensure_space((n / 4096 + 1) * (64 + 64 + 64 + 32 + 32 + 32 + 32 + 32 + 8) * 1024);  // the frame's chunks
  std::vector<double> pos(D * n), ori(D * n);
  std::vector<std::int32_t> image;
  if (period_x > 0) image.assign(D * n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    double x = c.x[i];
    if (period_x > 0) {
      const double wraps = std::floor(x / period_x);
      x -= period_x * wraps;
      image[D * i] = static_cast<std::int32_t>(wraps);
    }
    pos[D * i] = x;
    ori[D * i] = c.ux[i];
    if (D == 2) {
      pos[D * i + 1] = c.y[i];
      ori[D * i + 1] = c.uy[i];
    }
  }
  append_frame(series("particles/cells/position", 3, H5T_NATIVE_DOUBLE, 0.0, "um", D), step, time, pos.data(), n, D);
  if (period_x > 0)
    append_frame(series("particles/cells/image", 3, H5T_NATIVE_INT32, 0.0, "", D), step, time, image.data(), n, D);
  if (D == 2)
    append_frame(series("particles/cells/orientation", 3, H5T_NATIVE_DOUBLE, 0.0, "", D), step, time, ori.data(), n, D);
  append_frame(series("particles/cells/length", 2, H5T_NATIVE_DOUBLE, 0.0, "um"), step, time, c.length.data(), n, 1);
  append_frame(series("particles/cells/id", 2, H5T_NATIVE_INT64, -1.0, ""), step, time, c.id.data(), n, 1);
  append_frame(series("particles/cells/lineage", 2, H5T_NATIVE_INT64, -1.0, ""), step, time, c.lineage.data(), n, 1);
  append_frame(series("particles/cells/frozen", 2, H5T_NATIVE_UINT8, 0.0, ""), step, time, c.frozen.data(), n, 1);
  if (nutrient.size() == n)
    append_frame(series("particles/cells/nutrient", 2, H5T_NATIVE_DOUBLE, 0.0, ""), step, time, nutrient.data(), n, 1);
  if (growth_rate.size() == n)
    append_frame(series("particles/cells/growth_rate", 2, H5T_NATIVE_DOUBLE, 0.0, per_hour("").c_str()), step, time,
                 growth_rate.data(), n, 1);
}

void ResultWriter::append_front_profile(std::int64_t step, double time, const FrontProfile& f) {
  ensure_space((f.height.size() / 4096 + 1) * 2 * 64 * 1024);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  append_frame(series("observables/front_profile", 2, H5T_NATIVE_DOUBLE, nan, "um"), step, time, f.height.data(),
               f.height.size(), 1);
  append_frame(series("observables/front_profile_coordinate", 2, H5T_NATIVE_DOUBLE, nan, f.polar ? "rad" : "um"), step,
               time, f.coordinate.data(), f.coordinate.size(), 1);
}

void ResultWriter::append_nutrient(std::int64_t step, double time, const NutrientField& field) {
  ensure_space(field.values().size() * sizeof(double) + 64 * 1024);
  const hid_t f = static_cast<hid_t>(file_);
  const hsize_t ny = static_cast<hsize_t>(field.ny()), nx = static_cast<hsize_t>(field.nx());
  auto it = series_.find("fields/nutrient");
  if (it == series_.end()) {
    // The value is (frame, ny, nx) over the largest window so far; NaN where a frame's own
    // window does not reach.
    auto* s = new Series;
    s->rank = 3;
    s->type = H5T_NATIVE_DOUBLE;
    s->group = make_group(f, "fields/nutrient");
    const hsize_t zero = 0, chunk1 = 256;
    s->step = make_extendible(s->group, "step", H5T_NATIVE_INT64, 1, &zero, &chunk1, nullptr);
    s->time = make_extendible(s->group, "time", H5T_NATIVE_DOUBLE, 1, &zero, &chunk1, nullptr);
    set_unit(s->time, kHours);
    const hsize_t cur[3] = {0, 0, 0};
    const hsize_t chunk[3] = {1, std::min<hsize_t>(std::max<hsize_t>(ny, 1), 256), std::min<hsize_t>(std::max<hsize_t>(nx, 1), 256)};
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s->value = make_extendible(s->group, "value", H5T_NATIVE_DOUBLE, 3, cur, chunk, &nan);
    hid_t sp = H5Screate(H5S_SCALAR);
    hid_t dcpl = untimed(H5P_DATASET_CREATE);
    hid_t d = checked(H5Dcreate2(s->group, "spacing", H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
    const double h = field.spacing();
    check(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &h), "H5Dwrite");
    set_unit(d, "um");
    H5Dclose(d); H5Pclose(dcpl); H5Sclose(sp);
    it = series_.emplace("fields/nutrient", s).first;
  }
  Series& s = *it->second;
  append_scalar(s.step, H5T_NATIVE_INT64, s.frames, &step);
  append_scalar(s.time, H5T_NATIVE_DOUBLE, s.frames, &time);
  nutrient_ny_ = std::max<std::uint64_t>(nutrient_ny_, ny);
  nutrient_nx_ = std::max<std::uint64_t>(nutrient_nx_, nx);
  const hsize_t ext[3] = {s.frames + 1, nutrient_ny_, nutrient_nx_};
  check(H5Dset_extent(s.value, ext), "H5Dset_extent");
  if (ny * nx > 0) {
    hid_t fs = H5Dget_space(s.value);
    const hsize_t start[3] = {s.frames, 0, 0}, count[3] = {1, ny, nx};
    H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
    hid_t ms = H5Screate_simple(3, count, nullptr);
    check(H5Dwrite(s.value, H5T_NATIVE_DOUBLE, ms, fs, H5P_DEFAULT, field.values().data()), "H5Dwrite");
    H5Sclose(ms);
    H5Sclose(fs);
  }
  ++s.frames;
  const double origin[2] = {field.x_lo(), field.y_lo()};
  append_frame(series("fields/nutrient/origin", 2, H5T_NATIVE_DOUBLE, 0.0, "um"), step, time, origin, 2, 1);
  const std::int64_t shape[2] = {static_cast<std::int64_t>(ny), static_cast<std::int64_t>(nx)};
  append_frame(series("fields/nutrient/shape", 2, H5T_NATIVE_INT64, 0.0, ""), step, time, shape, 2, 1);
}

void ResultWriter::append_field_1d(const std::string& name, std::int64_t step, double time,
                                   const std::vector<double>& values, double spacing, const char* unit) {
  ensure_space((values.size() / 4096 + 1) * 64 * 1024);
  const std::string group = "fields/" + name;
  const bool fresh = series_.find(group) == series_.end();
  Series& s = series(group, 2, H5T_NATIVE_DOUBLE, std::numeric_limits<double>::quiet_NaN(), unit);
  if (fresh) {
    hid_t sp = H5Screate(H5S_SCALAR);
    hid_t dcpl = untimed(H5P_DATASET_CREATE);
    hid_t d = checked(H5Dcreate2(s.group, "spacing", H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
    check(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &spacing), "H5Dwrite");
    set_unit(d, "um");
    H5Dclose(d); H5Pclose(dcpl); H5Sclose(sp);
  }
  append_frame(s, step, time, values.data(), values.size(), 1);
}

void ResultWriter::write_timing(const std::vector<std::pair<std::string, double>>& figures) {
  hid_t g = make_group(static_cast<hid_t>(file_), "timing");
  for (const auto& [name, v] : figures) {
    if (H5Lexists(g, name.c_str(), H5P_DEFAULT) > 0) H5Ldelete(g, name.c_str(), H5P_DEFAULT);
    hid_t s = H5Screate(H5S_SCALAR);
    hid_t d = checked(H5Dcreate2(g, name.c_str(), H5T_NATIVE_DOUBLE, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), "H5Dcreate2");
    H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &v);
    H5Dclose(d);
    H5Sclose(s);
  }
  H5Gclose(g);
}

void ResultWriter::set_status(const std::string& status, const std::string& message) {
  write_string_attr(static_cast<hid_t>(file_), "status", status);
  write_string_attr(static_cast<hid_t>(file_), "message", message);
}

void ResultWriter::flush() { check(H5Fflush(static_cast<hid_t>(file_), H5F_SCOPE_LOCAL), "H5Fflush"); }

void ResultWriter::ensure_space(std::size_t bytes) const {
  // HDF5 does not recover from a failed write: the file stays half-flushed in its tables (the
  // library then loops closing it at exit, or crashes). So a write that would not fit is refused
  // before HDF5 sees it, with room left for what its caches hold since the last flush() (the
  // run flushes after every snapshot: the metrics' open chunks and metadata) and for the close.
  constexpr std::size_t kMargin = 256 * 1024;
  const std::size_t slash = tmp_path_.find_last_of('/');
  const std::string dir = slash == std::string::npos ? std::string(".") : tmp_path_.substr(0, slash + 1);
  struct statvfs v{};
  if (::statvfs(dir.c_str(), &v) != 0) return;  // cannot tell: let the write try
  const double free_bytes = static_cast<double>(v.f_bavail) * static_cast<double>(v.f_frsize);
  if (free_bytes < static_cast<double>(bytes + kMargin)) {
    std::ostringstream why;
    why << "cannot write the result: " << bytes << " bytes needed, " << static_cast<long long>(free_bytes) << " free in "
        << dir << " (" << std::strerror(ENOSPC) << ")";
    throw std::runtime_error(why.str());
  }
}

std::int64_t ResultWriter::bytes() const {
  hsize_t size = 0;
  return H5Fget_filesize(file_, &size) < 0 ? 0 : static_cast<std::int64_t>(size);
}

void ResultWriter::commit() {
  for (auto& [name, s] : series_) {
    H5Dclose(s->step); H5Dclose(s->time); H5Dclose(s->value); H5Gclose(s->group);
    delete s;
  }
  series_.clear();
  // Flushed before the close: a reader in this process (the daemon showing a running job) may
  // hold the file open, and then the close alone would leave the flush to the reader's close.
  check(H5Fflush(static_cast<hid_t>(file_), H5F_SCOPE_GLOBAL), "H5Fflush");
  check(H5Fclose(static_cast<hid_t>(file_)), "H5Fclose");
  file_ = -1;
  // Durable before it becomes visible under the final name.
  if (int fd = ::open(tmp_path_.c_str(), O_RDONLY); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (std::rename(tmp_path_.c_str(), final_path_.c_str()) != 0)
    throw std::runtime_error("cannot rename " + tmp_path_ + " to " + final_path_);
  committed_ = true;
}

}  // namespace colony
