#include "engine/output/h5_writer.hpp"

#include <hdf5.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "engine/output/state_archive.hpp"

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
                      const hsize_t* chunk, const void* fill, unsigned fixed = 0, bool deflate = false) {
  hsize_t maxd[3];
  for (int k = 0; k < rank; ++k) maxd[k] = (fixed >> k) & 1u ? cur[k] : H5S_UNLIMITED;
  hid_t s = H5Screate_simple(rank, cur, maxd);
  hid_t dcpl = untimed(H5P_DATASET_CREATE);
  check(H5Pset_chunk(dcpl, rank, chunk), "H5Pset_chunk");
  if (deflate) {  // byte shuffle, then zlib at level 1: cheap to write, and what every HDF5 reader has
    check(H5Pset_shuffle(dcpl), "H5Pset_shuffle");
    check(H5Pset_deflate(dcpl, 1), "H5Pset_deflate");
  }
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

// Test hook (docs/ARCHITECTURE.md, "Checkpoints"): COLONY_TEST_KILL=WHERE:N kills this process
// with SIGKILL in the middle of the N-th write of kind WHERE (checkpoint, journal, snapshot), to
// test that a run survives a kill at exactly the worst moment. Unset: never.
bool kill_due(const char* where) {
  static const std::string spec = [] {
    const char* e = std::getenv("COLONY_TEST_KILL");
    return std::string(e ? e : "");
  }();
  if (spec.empty()) return false;
  const std::size_t colon = spec.find(':');
  if (colon == std::string::npos || spec.compare(0, colon, where) != 0) return false;
  static std::atomic<long> seen{0};
  return ++seen == std::atol(spec.c_str() + colon + 1);
}
void kill_now() { ::kill(::getpid(), SIGKILL); }

double wall_clock() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Writes all of n bytes (a short write is retried; a failure throws, naming the disk's error).
void write_all(int fd, const char* data, std::size_t n, const std::string& what) {
  while (n > 0) {
    const ssize_t k = ::write(fd, data, n);
    if (k < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot write " + what + " (" + std::strerror(errno) + ")");
    }
    data += k;
    n -= static_cast<std::size_t>(k);
  }
}

void fsync_dir(const std::string& dir) {
  if (int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

std::string read_whole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// J2: a frame may be one block of a larger one (offset, total); the chunking and filters of a
// series are in its first frame. A journal of another version is refused (its checkpoint too).
constexpr char kJournalMagic[8] = {'C', 'O', 'L', 'O', 'N', 'Y', 'J', '2'};

// The element types a series may hold, as the journal names them.
hid_t h5_type(std::uint8_t t) {
  switch (t) {
    case 0: return H5T_NATIVE_DOUBLE;
    case 1: return H5T_NATIVE_INT64;
    case 2: return H5T_NATIVE_INT32;
    case 3: return H5T_NATIVE_UINT8;
  }
  throw StateError("result journal: unknown element type " + std::to_string(t));
}
std::size_t type_size(std::uint8_t t) {
  static const std::size_t sizes[] = {8, 8, 4, 1};
  if (t > 3) throw StateError("result journal: unknown element type " + std::to_string(t));
  return sizes[t];
}
template <class T> constexpr std::uint8_t type_code();
template <> constexpr std::uint8_t type_code<double>() { return 0; }
template <> constexpr std::uint8_t type_code<std::int64_t>() { return 1; }
template <> constexpr std::uint8_t type_code<std::int32_t>() { return 2; }
template <> constexpr std::uint8_t type_code<std::uint8_t>() { return 3; }

template <class T>
void put_raw(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
void put_str(std::string& out, const std::string& v) {
  put_raw(out, static_cast<std::uint32_t>(v.size()));
  out += v;
}

// Reads a journal record's fields, refusing to run past its end.
struct Cursor {
  const char* p;
  std::size_t n, at = 0;
  template <class T>
  T get() {
    if (at + sizeof(T) > n) throw StateError("result journal: a record is shorter than its fields");
    T v;
    std::memcpy(&v, p + at, sizeof v);
    at += sizeof v;
    return v;
  }
  std::string str() {
    const auto k = get<std::uint32_t>();
    return std::string(take(k), k);
  }
  const char* take(std::size_t k) {
    if (k > n - at) throw StateError("result journal: a record is shorter than its fields");
    const char* q = p + at;
    at += k;
    return q;
  }
};

}  // namespace

// One frame of one series, as put() writes it and the journal holds it. data points at the
// caller's array (or at `owned`, for a frame read back from the journal).
struct ResultWriter::Frame {
  std::string group;
  std::uint8_t rank = 1;  // of value: 1 (frame), 2 (frame, n), 3 (frame, n, m)
  std::uint8_t type = 0;  // 0 f64, 1 i64, 2 i32, 3 u8
  std::uint8_t fixed = 0;  // bit k: dimension k of value keeps the first frame's extent
  double fill = 0;
  std::string unit;
  std::uint64_t chunk[3] = {256, 0, 0};
  double spacing = std::numeric_limits<double>::quiet_NaN();  // finite: a "spacing" dataset (um) made with the series
  std::int64_t step = 0;
  double time = 0;
  std::uint64_t dims[2] = {1, 1};  // this record's extent beyond the frame axis
  // A frame written in blocks: this record holds elements [offset, offset + dims[0]) of a frame
  // of `total` along its first axis beyond the frame axis (one block: offset 0, total dims[0]).
  std::uint64_t offset = 0, total = 1;
  std::uint8_t deflate = 0;  // 1: the series is created with shuffle + deflate
  const char* data = nullptr;
  std::size_t bytes = 0;
  std::string owned;
};

namespace {

using Frame = ResultWriter::Frame;

// A frame of a series of rank 1 (a scalar per frame), 2 ((frame, n)) or 3 ((frame, n, components),
// components fixed), chunked as every series of this file is.
template <class T>
Frame make_frame(const std::string& group, int rank, double fill, const std::string& unit, std::int64_t step,
                 double time, const T* data, std::size_t n, std::size_t components = 1) {
  Frame f;
  f.group = group;
  f.rank = static_cast<std::uint8_t>(rank);
  f.type = type_code<T>();
  f.fill = fill;
  f.unit = unit;
  f.step = step;
  f.time = time;
  if (rank == 1) {
    f.chunk[0] = 256;
  } else {
    f.chunk[0] = 1;
    f.chunk[1] = 4096;
    f.chunk[2] = components;
    f.dims[0] = n;
    f.dims[1] = components;
    if (rank == 3) f.fixed = 4;
  }
  f.total = f.dims[0];
  f.data = reinterpret_cast<const char*>(data);
  f.bytes = (rank == 1 ? 1 : n * (rank == 3 ? components : 1)) * sizeof(T);
  return f;
}

void encode_header(std::string& out, const Frame& f) {
  put_str(out, f.group);
  put_raw(out, f.rank); put_raw(out, f.type); put_raw(out, f.fixed);
  put_raw(out, f.fill);
  put_str(out, f.unit);
  for (auto c : f.chunk) put_raw(out, c);
  put_raw(out, f.spacing);
  put_raw(out, f.step); put_raw(out, f.time);
  for (auto d : f.dims) put_raw(out, d);
  put_raw(out, f.offset); put_raw(out, f.total); put_raw(out, f.deflate);
  put_raw(out, static_cast<std::uint64_t>(f.bytes));
}

Frame decode(Cursor& c) {
  Frame f;
  f.group = c.str();
  f.rank = c.get<std::uint8_t>(); f.type = c.get<std::uint8_t>(); f.fixed = c.get<std::uint8_t>();
  f.fill = c.get<double>();
  f.unit = c.str();
  for (auto& k : f.chunk) k = c.get<std::uint64_t>();
  f.spacing = c.get<double>();
  f.step = c.get<std::int64_t>(); f.time = c.get<double>();
  for (auto& d : f.dims) d = c.get<std::uint64_t>();
  f.offset = c.get<std::uint64_t>(); f.total = c.get<std::uint64_t>(); f.deflate = c.get<std::uint8_t>();
  const auto n = c.get<std::uint64_t>();
  if (f.rank < 1 || f.rank > 3 || f.group.empty()) throw StateError("result journal: a frame of an impossible shape");
  for (int k = 0; k < f.rank; ++k)
    if (f.chunk[k] == 0 || f.chunk[k] > (1u << 24)) throw StateError("result journal: a frame of an impossible chunk shape");
  if (f.dims[0] > (1ull << 40) || f.dims[1] > (1ull << 20) || f.total > (1ull << 40) || f.offset > f.total ||
      f.dims[0] > f.total - f.offset || (f.rank == 1 && (f.offset != 0 || f.total != 1)) || f.deflate > 1)
    throw StateError("result journal: a frame of an impossible shape");
  const std::uint64_t expect = (f.rank == 1 ? 1 : f.dims[0] * (f.rank == 3 ? f.dims[1] : 1)) * type_size(f.type);
  if (n != expect) throw StateError("result journal: a frame's size does not match its shape");
  f.owned.assign(c.take(n), n);
  f.data = f.owned.data();
  f.bytes = n;
  return f;
}

}  // namespace

struct ResultWriter::Series {
  hid_t group = -1, step = -1, time = -1, value = -1;
  hid_t type = -1;
  int rank = 1;
  hsize_t frames = 0;
  hsize_t ext[3] = {0, 0, 0};  // the value's extent
};

std::string ResultWriter::work_dir(const std::string& final_path) { return final_path + ".partial"; }

ResultWriter::ResultWriter(std::string final_path, bool resuming)
    : final_path_(std::move(final_path)), dir_(work_dir(final_path_)), tmp_path_(dir_ + "/result.h5") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) throw std::runtime_error("cannot create the work folder " + dir_ + " (" + ec.message() + ")");
  lock_ = ::open((dir_ + "/lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_ < 0) throw std::runtime_error("cannot open " + dir_ + "/lock (" + std::strerror(errno) + ")");
  if (::flock(lock_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_);
    lock_ = -1;
    throw std::runtime_error("another run is writing " + final_path_ + " (its work folder " + dir_ + " is locked)");
  }
  try {
    open_journal(resuming);
    create_file();
  } catch (...) {
    // No destructor for a constructor that throws: the descriptors and the lock go here.
    if (journal_ >= 0) ::close(journal_);
    ::close(lock_);
    throw;
  }
  // Until resume() has rebuilt the file, a failure must leave the checkpoints and the journal
  // as they were (the one before may still be good).
  keep_ = resuming;
}

void ResultWriter::open_journal(bool resuming) {
  const std::string journal = dir_ + "/journal";
  std::error_code ec;
  if (!resuming) {
    for (const char* f : {"journal", "checkpoint", "checkpoint.prev", "checkpoint.tmp", "result.h5"})
      std::filesystem::remove(dir_ + "/" + f, ec);
    journal_ = ::open(journal.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (journal_ < 0) throw std::runtime_error("cannot create " + journal + " (" + std::strerror(errno) + ")");
    write_all(journal_, kJournalMagic, sizeof kJournalMagic, journal);
    journal_bytes_ = sizeof kJournalMagic;
  } else {
    journal_ = ::open(journal.c_str(), O_RDWR | O_CLOEXEC);
    if (journal_ < 0) throw StateError("the checkpoint's journal " + journal + " cannot be opened (" + std::strerror(errno) + ")");
  }
}

void ResultWriter::create_file() {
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
  if (checkpointing_.joinable()) checkpointing_.join();
  for (auto& [name, s] : series_) {
    H5Dclose(s->step); H5Dclose(s->time); H5Dclose(s->value); H5Gclose(s->group);
    delete s;
  }
  // Abandoned (an error, perhaps a full disk: ensure_space keeps room for this close's own
  // flush) or committed: closed, and the work folder removed. Nothing half-written was ever
  // under the final name. Kept when the run stopped to be resumed (keep_for_resume), and, by
  // nature, when the process was killed.
  if (file_ >= 0) H5Fclose(static_cast<hid_t>(file_));
  if (journal_ >= 0) ::close(journal_);
  if (!keep_) {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  if (lock_ >= 0) ::close(lock_);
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

void ResultWriter::put_hdf5(const Frame& f) {
  auto it = series_.find(f.group);
  if (it == series_.end()) {
    auto* s = new Series;
    s->rank = f.rank;
    s->type = h5_type(f.type);
    s->group = make_group(static_cast<hid_t>(file_), f.group);
    const hsize_t zero = 0, chunk1 = 256;
    s->step = make_extendible(s->group, "step", H5T_NATIVE_INT64, 1, &zero, &chunk1, nullptr);
    s->time = make_extendible(s->group, "time", H5T_NATIVE_DOUBLE, 1, &zero, &chunk1, nullptr);
    set_unit(s->time, kHours);
    for (int k = 1; k < f.rank; ++k)
      if ((f.fixed >> k) & 1u) s->ext[k] = f.dims[k - 1];
    const hsize_t chunk[3] = {f.chunk[0], f.chunk[1], f.chunk[2]};
    union { double d; std::int64_t i64; std::int32_t i32; std::uint8_t u8; } fill{};
    switch (f.type) {
      case 0: fill.d = f.fill; break;
      case 1: fill.i64 = static_cast<std::int64_t>(f.fill); break;
      case 2: fill.i32 = static_cast<std::int32_t>(f.fill); break;
      default: fill.u8 = static_cast<std::uint8_t>(f.fill); break;
    }
    s->value = make_extendible(s->group, "value", s->type, f.rank, s->ext, chunk, &fill, f.fixed, f.deflate != 0);
    set_unit(s->value, f.unit);
    if (std::isfinite(f.spacing)) {
      hid_t sp = H5Screate(H5S_SCALAR);
      hid_t dcpl = untimed(H5P_DATASET_CREATE);
      hid_t d = checked(H5Dcreate2(s->group, "spacing", H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
      check(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &f.spacing), "H5Dwrite");
      set_unit(d, "um");
      H5Dclose(d); H5Pclose(dcpl); H5Sclose(sp);
    }
    it = series_.emplace(f.group, s).first;
  }
  Series& s = *it->second;
  if (s.rank != f.rank || s.type != h5_type(f.type)) throw StateError("result journal: a frame of another shape than its series " + f.group);
  // A frame's first block makes the frame (step, time, extent); its last one completes it.
  if (f.offset == 0) {
    append_scalar(s.step, H5T_NATIVE_INT64, s.frames, &f.step);
    append_scalar(s.time, H5T_NATIVE_DOUBLE, s.frames, &f.time);
  }
  if (s.rank == 1) {
    append_scalar(s.value, s.type, s.frames, f.data);
  } else {
    if (f.offset == 0) {
      s.ext[0] = s.frames + 1;
      s.ext[1] = std::max<hsize_t>(s.ext[1], f.total);
      if (s.rank == 3) s.ext[2] = std::max<hsize_t>(s.ext[2], f.dims[1]);
      check(H5Dset_extent(s.value, s.ext), "H5Dset_extent");
    }
    const hsize_t start[3] = {s.frames, f.offset, 0}, count[3] = {1, f.dims[0], f.dims[1]};
    if (f.bytes > 0) {
      hid_t fs = H5Dget_space(s.value);
      H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
      hid_t ms = H5Screate_simple(s.rank, count, nullptr);
      check(H5Dwrite(s.value, s.type, ms, fs, H5P_DEFAULT, f.data), "H5Dwrite");
      H5Sclose(ms);
      H5Sclose(fs);
    }
  }
  if (f.offset + (s.rank == 1 ? 1 : f.dims[0]) >= f.total) ++s.frames;
}

// A journal record: u64 payload length | payload | u32 CRC-32 of the payload; the payload is
// u32 frame count, then per frame its header (encode_header) and its data. One record per call:
// a record cut short by a kill is beyond every checkpoint's position, and cut off at resume.
void ResultWriter::put(const std::vector<Frame>& frames) {
  std::uint64_t length = sizeof(std::uint32_t);
  std::string head;
  put_raw(head, static_cast<std::uint32_t>(frames.size()));
  std::vector<std::string> headers(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    encode_header(headers[k], frames[k]);
    length += headers[k].size() + frames[k].bytes;
  }
  std::string out;
  put_raw(out, length);
  out += head;
  std::uint32_t crc = crc32_of(head.data(), head.size());
  const std::string what = dir_ + "/journal";
  const bool kill_mid_record = kill_due("journal");
  for (std::size_t k = 0; k < frames.size(); ++k) {
    out += headers[k];
    crc = crc32_of(headers[k].data(), headers[k].size(), crc);
    crc = crc32_of(frames[k].data, frames[k].bytes, crc);
    if (frames[k].bytes < (64u << 10)) {
      out.append(frames[k].data, frames[k].bytes);
    } else {  // large: straight from the caller's array
      write_all(journal_, out.data(), out.size(), what);
      out.clear();
      if (kill_mid_record) kill_now();
      write_all(journal_, frames[k].data, frames[k].bytes, what);
    }
  }
  put_raw(out, crc);
  if (kill_mid_record) {
    write_all(journal_, out.data(), out.size() / 2, what);
    kill_now();
  }
  write_all(journal_, out.data(), out.size(), what);
  journal_bytes_ += sizeof(std::uint64_t) + length + sizeof(std::uint32_t);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    put_hdf5(frames[k]);
    // Half a snapshot in the HDF5 file (the cells' or the nutrient's frames).
    if (k == frames.size() / 2 && frames.size() > 2 && frames[0].group.rfind("observables/", 0) != 0 && kill_due("snapshot"))
      kill_now();
  }
}

void ResultWriter::resume(const Checkpoint& c) {
  const std::string what = dir_ + "/journal";
  struct stat st{};
  if (::fstat(journal_, &st) != 0 || static_cast<std::uint64_t>(st.st_size) < c.journal_bytes)
    throw StateError("the journal " + what + " is shorter (" + std::to_string(st.st_size) + " bytes) than its checkpoint says (" +
                     std::to_string(c.journal_bytes) + ")");
  std::ifstream in(what, std::ios::binary);
  char magic[sizeof kJournalMagic] = {};
  in.read(magic, sizeof magic);
  if (!in || std::memcmp(magic, kJournalMagic, sizeof magic) != 0) throw StateError(what + " is not a result journal");
  std::uint64_t at = sizeof magic;
  std::string payload;
  while (at < c.journal_bytes) {
    std::uint64_t length = 0;
    std::uint32_t crc = 0;
    if (c.journal_bytes - at < sizeof length + sizeof crc)
      throw StateError(what + ": the checkpoint's position is not at a record boundary");
    in.read(reinterpret_cast<char*>(&length), sizeof length);
    if (!in || length > c.journal_bytes - at - sizeof length - sizeof crc)
      throw StateError(what + ": the record at byte " + std::to_string(at) + " runs past the checkpoint's position");
    payload.resize(length);
    in.read(payload.data(), static_cast<std::streamsize>(length));
    in.read(reinterpret_cast<char*>(&crc), sizeof crc);
    if (!in || crc32_of(payload.data(), payload.size()) != crc)
      throw StateError(what + ": the record at byte " + std::to_string(at) + " is damaged (checksum mismatch)");
    Cursor cur{payload.data(), payload.size()};
    const auto n = cur.get<std::uint32_t>();
    try {
      for (std::uint32_t k = 0; k < n; ++k) put_hdf5(decode(cur));
    } catch (const StateError&) {
      throw;
    } catch (const std::exception& e) {  // HDF5 refusing what the record describes: the record is not usable
      throw StateError(what + ": the record at byte " + std::to_string(at) + " cannot be written back (" + e.what() + ")");
    }
    at += sizeof length + length + sizeof crc;
  }
  if (at != c.journal_bytes) throw StateError(what + ": the checkpoint's position is not at a record boundary");
  if (::ftruncate(journal_, static_cast<off_t>(c.journal_bytes)) != 0 ||
      ::lseek(journal_, static_cast<off_t>(c.journal_bytes), SEEK_SET) < 0)
    throw std::runtime_error("cannot cut " + what + " at its checkpoint (" + std::strerror(errno) + ")");
  journal_bytes_ = c.journal_bytes;
  flush();
  // Resumed from the one before: the newer one, refused, must not become the next fallback.
  if (c.file.size() >= 5 && c.file.compare(c.file.size() - 5, 5, ".prev") == 0) {
    std::error_code ec;
    std::filesystem::remove(dir_ + "/checkpoint", ec);
  }
}

void ResultWriter::resumed() { keep_ = false; }

// A checkpoint file: "COLONYCK", a u64 length, an archive of the checkpoint's own fields (spec,
// journal_bytes, step, time, wall_seconds, attempt, taken_at), then the state archive as it is
// (both with their CRC): the large state is written without a copy.
constexpr char kCheckpointMagic[8] = {'C', 'O', 'L', 'O', 'N', 'Y', 'C', 'K'};

// The checkpoint's own fields, in order, for a StateWriter or a StateReader: one list for both.
template <class Archive>
void checkpoint_fields(Archive& a, Checkpoint& c) {
  a.bytes("spec", c.spec);
  a.io("journal_bytes", c.journal_bytes);
  a.io("step", c.step);
  a.io("time", c.time);
  a.io("wall_seconds", c.wall_seconds);
  a.io("attempt", c.attempt);
  a.io("taken_at", c.taken_at);
}

void ResultWriter::checkpoint(Checkpoint& c, std::size_t state_size, const std::function<void(StateWriter&)>& write_state) {
  wait_checkpoint();
  c.journal_bytes = journal_bytes_;
  StateWriter w;
  checkpoint_fields(w, c);
  const std::string meta = w.finish();
  ensure_space((meta.size() + state_size) / 2 + 1);  // ensure_space counts every byte twice
  // The bytes go to the temporary file here, from the model's own arrays through a 1 MiB
  // buffer (into the page cache: ~0.3 s for a 1e7-cell state); the syncs and the rename, the
  // slow part, on a thread of their own while the run goes on.
  Checkpoint done = c;  // what the run reports once it is durable
  done.state.clear();
  const std::string tmp = dir_ + "/checkpoint.tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot create " + tmp + " (" + std::strerror(errno) + ")");
  try {
    const std::uint64_t n = meta.size();
    write_all(fd, kCheckpointMagic, sizeof kCheckpointMagic, tmp);
    write_all(fd, reinterpret_cast<const char*>(&n), sizeof n, tmp);
    write_all(fd, meta.data(), meta.size(), tmp);
    const bool kill = kill_due("checkpoint");  // half the state on the disk, then the kill
    std::size_t written = 0;
    StateWriter out([&](const char* data, std::size_t k) {
      if (kill && written + k >= state_size / 2) {
        write_all(fd, data, state_size / 2 - written, tmp);
        kill_now();
      }
      write_all(fd, data, k, tmp);
      written += k;
    });
    write_state(out);
    out.finish();
    if (written != state_size)
      throw std::logic_error("checkpoint state: counted " + std::to_string(state_size) + " bytes, wrote " + std::to_string(written));
  } catch (...) {
    ::close(fd);
    std::remove(tmp.c_str());
    throw;
  }
  auto job = [this, fd, tmp, done = std::move(done)]() {
    const double t0 = wall_clock();
    try {
      // The journal first: a checkpoint must never point past what is on the disk.
      const std::string final = dir_ + "/checkpoint";
      try {
        if (::fdatasync(journal_) != 0) throw std::runtime_error("cannot sync " + dir_ + "/journal (" + std::strerror(errno) + ")");
        if (::fsync(fd) != 0) throw std::runtime_error("cannot sync " + tmp + " (" + std::strerror(errno) + ")");
      } catch (...) {
        ::close(fd);
        std::remove(tmp.c_str());
        throw;
      }
      ::close(fd);
      // The one before stays as a fallback, should this one be found damaged.
      if (std::filesystem::exists(final)) std::rename(final.c_str(), (dir_ + "/checkpoint.prev").c_str());
      if (std::rename(tmp.c_str(), final.c_str()) != 0)
        throw std::runtime_error("cannot rename " + tmp + " to " + final + " (" + std::strerror(errno) + ")");
      fsync_dir(dir_);
      std::lock_guard lock(checkpoint_mu_);
      completed_ = done;
      write_seconds_ += wall_clock() - t0;
    } catch (...) {
      std::lock_guard lock(checkpoint_mu_);
      checkpoint_error_ = std::current_exception();
    }
  };
  try {
    checkpointing_ = std::thread(std::move(job));
  } catch (...) {  // no thread to hand the file to
    ::close(fd);
    std::remove(tmp.c_str());
    throw;
  }
}

void ResultWriter::wait_checkpoint() {
  if (checkpointing_.joinable()) checkpointing_.join();
  std::exception_ptr e;
  {
    std::lock_guard lock(checkpoint_mu_);
    std::swap(e, checkpoint_error_);
  }
  if (e) std::rethrow_exception(e);
}

double ResultWriter::checkpoint_write_seconds() {
  std::lock_guard lock(checkpoint_mu_);
  return write_seconds_;
}

std::optional<Checkpoint> ResultWriter::completed_checkpoint() {
  std::lock_guard lock(checkpoint_mu_);
  std::optional<Checkpoint> c;
  std::swap(c, completed_);
  return c;
}

static std::optional<Checkpoint> read_checkpoint_file(const std::string& path, std::string& why) {
  Checkpoint c;
  try {
    std::string bytes = read_whole(path);
    std::uint64_t n = 0;
    if (bytes.size() < sizeof kCheckpointMagic + sizeof n || std::memcmp(bytes.data(), kCheckpointMagic, sizeof kCheckpointMagic) != 0)
      throw StateError("not a checkpoint (bad magic)");
    std::memcpy(&n, bytes.data() + sizeof kCheckpointMagic, sizeof n);
    const std::size_t at = sizeof kCheckpointMagic + sizeof n;
    if (n > bytes.size() - at) throw StateError("checkpoint: truncated");
    StateReader r(bytes.substr(at, n));
    checkpoint_fields(r, c);
    r.done();
    bytes.erase(0, at + n);
    // The state's own magic, version and checksum, before anyone relies on it.
    StateReader check(std::move(bytes));
    c.state = std::move(check).release();
  } catch (const std::exception& e) {
    why = path + ": " + e.what();
    return std::nullopt;
  }
  return c;
}

std::vector<Checkpoint> ResultWriter::checkpoints(const std::string& final_path, std::vector<std::string>* refused) {
  std::vector<Checkpoint> out;
  for (const char* name : {"checkpoint", "checkpoint.prev"}) {
    const std::string path = work_dir(final_path) + "/" + name;
    if (!std::filesystem::exists(path)) continue;
    std::string why;
    if (auto c = read_checkpoint_file(path, why)) {
      c->file = path;
      out.push_back(std::move(*c));
    }
    else if (refused) refused->push_back(why);
  }
  return out;
}

void ResultWriter::append_observables(const Metrics& m) {
  ensure_space(13 * 3 * 2048);  // a new 256-sample chunk of every series
  const double d[] = {m.biomass, m.nutrient_consumed, m.front_position, m.roughness, m.width, m.speed,
                      m.max_overlap, m.mean_overlap, m.packing_fraction, m.active_layer_width, m.dt};
  static const char* const names[] = {"biomass", "nutrient_consumed", "front_position", "roughness", "width", "speed",
                                      "max_overlap", "mean_overlap", "packing_fraction", "active_layer_width", "dt"};
  // c (the spec's units) x area for nutrient_consumed
  const std::string units[] = {"um+2", "", "um", "um+2", "um", per_hour("um"), "", "", "", "um", kHours};
  const std::int64_t counts[] = {m.cells, m.frozen_cells};
  std::vector<Frame> f;
  f.push_back(make_frame("observables/cells", 1, 0.0, "", m.step, m.time, &counts[0], 1));
  f.push_back(make_frame("observables/frozen_cells", 1, 0.0, "", m.step, m.time, &counts[1], 1));
  for (std::size_t k = 0; k < std::size(d); ++k)
    f.push_back(make_frame(std::string("observables/") + names[k], 1, 0.0, units[k], m.step, m.time, &d[k], 1));
  put(f);
}

void ResultWriter::append_cells(std::int64_t step, double time, const Cells& c, double period_x, int dim,
                                const std::vector<double>& nutrient, const std::vector<double>& growth_rate) {
  append_cells(step, time, c.size(), dim, period_x, [&](std::size_t begin, std::size_t end, CellBlock& b) {
    b.x.assign(c.x.begin() + begin, c.x.begin() + end);
    b.y.assign(c.y.begin() + begin, c.y.begin() + end);
    b.ux.assign(c.ux.begin() + begin, c.ux.begin() + end);
    b.uy.assign(c.uy.begin() + begin, c.uy.begin() + end);
    b.length.assign(c.length.begin() + begin, c.length.begin() + end);
    b.id.assign(c.id.begin() + begin, c.id.begin() + end);
    b.lineage.assign(c.lineage.begin() + begin, c.lineage.begin() + end);
    b.frozen.assign(c.frozen.begin() + begin, c.frozen.begin() + end);
    if (nutrient.size() == c.size()) b.nutrient.assign(nutrient.begin() + begin, nutrient.begin() + end);
    if (growth_rate.size() == c.size()) b.growth_rate.assign(growth_rate.begin() + begin, growth_rate.begin() + end);
  });
}

void ResultWriter::append_cells(std::int64_t step, double time, std::size_t n, int dim, double period_x,
                                const std::function<void(std::size_t, std::size_t, CellBlock&)>& fill) {
  const std::size_t D = static_cast<std::size_t>(dim);
  // Every series at its full size uncompressed (deflate grows incompressible data by 0.1% at
  // most; a chunk's unused part is fill values, which compress to nothing), plus 64 KiB each.
  ensure_space(n * (D * (8 + 4 + 8) + 8 + 8 + 8 + 1 + 8 + 8) / 100 * 101 + 10 * (64u << 10));
  CellBlock b;
  std::vector<double> pos, ori;
  std::vector<std::int32_t> image;
  bool with_nutrient = false, with_rate = false;
  std::size_t begin = 0;
  do {
    const std::size_t end = std::min(n, begin + kCellBlock), k = end - begin;
    b.nutrient.clear();
    b.growth_rate.clear();
    fill(begin, end, b);
    if (begin == 0) {
      with_nutrient = b.nutrient.size() == k;
      with_rate = b.growth_rate.size() == k;
    }
    for (std::size_t s : {b.x.size(), b.ux.size(), b.length.size(), b.id.size(), b.lineage.size(), b.frozen.size()})
      if (s != k) throw std::logic_error("append_cells: a block's arrays are not of its size");
    if ((D == 2 && (b.y.size() != k || b.uy.size() != k)) || (with_nutrient && b.nutrient.size() != k) ||
        (with_rate && b.growth_rate.size() != k))
      throw std::logic_error("append_cells: a block's arrays are not of its size");
    pos.resize(D * k);
    ori.resize(D * k);
    image.assign(period_x > 0 ? D * k : 0, 0);
    for (std::size_t i = 0; i < k; ++i) {
      double x = b.x[i];
      if (period_x > 0) {
        const double wraps = std::floor(x / period_x);
        x -= period_x * wraps;
        image[D * i] = static_cast<std::int32_t>(wraps);
      }
      pos[D * i] = x;
      ori[D * i] = b.ux[i];
      if (D == 2) {
        pos[D * i + 1] = b.y[i];
        ori[D * i + 1] = b.uy[i];
      }
    }
    std::vector<Frame> f;
    f.push_back(make_frame("particles/cells/position", 3, 0.0, "um", step, time, pos.data(), k, D));
    if (period_x > 0) f.push_back(make_frame("particles/cells/image", 3, 0.0, "", step, time, image.data(), k, D));
    if (D == 2) f.push_back(make_frame("particles/cells/orientation", 3, 0.0, "", step, time, ori.data(), k, D));
    f.push_back(make_frame("particles/cells/length", 2, 0.0, "um", step, time, b.length.data(), k));
    f.push_back(make_frame("particles/cells/id", 2, -1.0, "", step, time, b.id.data(), k));
    f.push_back(make_frame("particles/cells/lineage", 2, -1.0, "", step, time, b.lineage.data(), k));
    f.push_back(make_frame("particles/cells/frozen", 2, 0.0, "", step, time, b.frozen.data(), k));
    if (with_nutrient) f.push_back(make_frame("particles/cells/nutrient", 2, 0.0, "", step, time, b.nutrient.data(), k));
    if (with_rate)
      f.push_back(make_frame("particles/cells/growth_rate", 2, 0.0, per_hour(""), step, time, b.growth_rate.data(), k));
    // Chunks of one block's width: a block writes whole chunks (none is read back to be
    // completed), and a 1e7-cell frame is 153 of them per series, compressed.
    for (Frame& fr : f) {
      fr.offset = begin;
      fr.total = n;
      fr.chunk[1] = kCellChunk;
      fr.deflate = 1;
    }
    put(f);
    begin = end;
  } while (begin < n);
}

void ResultWriter::append_front_profile(std::int64_t step, double time, const FrontProfile& p) {
  ensure_space((p.height.size() / 4096 + 1) * 2 * 64 * 1024);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  put({make_frame("observables/front_profile", 2, nan, "um", step, time, p.height.data(), p.height.size()),
       make_frame("observables/front_profile_coordinate", 2, nan, p.polar ? "rad" : "um", step, time, p.coordinate.data(),
                  p.coordinate.size())});
}

void ResultWriter::append_nutrient(std::int64_t step, double time, const NutrientField& field) {
  ensure_space(field.values().size() * sizeof(double) + 64 * 1024);
  const std::uint64_t ny = static_cast<std::uint64_t>(field.ny()), nx = static_cast<std::uint64_t>(field.nx());
  // The value is (frame, ny, nx) over the largest window so far; NaN where a frame's own window
  // does not reach. Chunks of at most 256 x 256 nodes, from the first frame's window.
  Frame v;
  v.group = "fields/nutrient";
  v.rank = 3;
  v.type = 0;
  v.fill = std::numeric_limits<double>::quiet_NaN();
  v.chunk[0] = 1;
  v.chunk[1] = std::min<std::uint64_t>(std::max<std::uint64_t>(ny, 1), 256);
  v.chunk[2] = std::min<std::uint64_t>(std::max<std::uint64_t>(nx, 1), 256);
  v.spacing = field.spacing();
  v.step = step;
  v.time = time;
  v.dims[0] = ny;
  v.dims[1] = nx;
  v.total = ny;
  v.data = reinterpret_cast<const char*>(field.values().data());
  v.bytes = ny * nx * sizeof(double);
  const double origin[2] = {field.x_lo(), field.y_lo()};
  const std::int64_t shape[2] = {static_cast<std::int64_t>(ny), static_cast<std::int64_t>(nx)};
  put({v, make_frame("fields/nutrient/origin", 2, 0.0, "um", step, time, origin, 2),
       make_frame("fields/nutrient/shape", 2, 0.0, "", step, time, shape, 2)});
}

void ResultWriter::append_field_1d(const std::string& name, std::int64_t step, double time,
                                   const std::vector<double>& values, double spacing, const char* unit) {
  ensure_space((values.size() / 4096 + 1) * 64 * 1024);
  Frame f = make_frame("fields/" + name, 2, std::numeric_limits<double>::quiet_NaN(), unit, step, time, values.data(),
                       values.size());
  f.spacing = spacing;
  put({f});
}

void ResultWriter::write_final_state(std::size_t state_size, const std::function<void(StateWriter&)>& write_state) {
  ensure_space(state_size + 64 * 1024);
  hid_t g = make_group(static_cast<hid_t>(file_), "checkpoint");
  // Extended as the state's pieces arrive (StateWriter's sink): never held whole in memory.
  const hsize_t zero = 0, unlimited = H5S_UNLIMITED;
  const hsize_t chunk = std::max<hsize_t>(1, std::min<hsize_t>(state_size, 1u << 20));
  hid_t s = H5Screate_simple(1, &zero, &unlimited);
  hid_t dcpl = untimed(H5P_DATASET_CREATE);
  check(H5Pset_chunk(dcpl, 1, &chunk), "H5Pset_chunk");
  check(H5Pset_deflate(dcpl, 1), "H5Pset_deflate");
  hid_t d = checked(H5Dcreate2(g, "state", H5T_NATIVE_UINT8, s, H5P_DEFAULT, dcpl, H5P_DEFAULT), "H5Dcreate2");
  H5Pclose(dcpl); H5Sclose(s);
  hsize_t at = 0;
  try {
    StateWriter out([&](const char* data, std::size_t k) {
      const hsize_t end = at + k, count = k;
      check(H5Dset_extent(d, &end), "H5Dset_extent");
      hid_t fs = checked(H5Dget_space(d), "H5Dget_space");
      hid_t ms = H5Screate_simple(1, &count, nullptr);
      herr_t e = ms < 0 ? -1 : H5Sselect_hyperslab(fs, H5S_SELECT_SET, &at, nullptr, &count, nullptr);
      if (e >= 0) e = H5Dwrite(d, H5T_NATIVE_UINT8, ms, fs, H5P_DEFAULT, data);
      if (ms >= 0) H5Sclose(ms);
      H5Sclose(fs);
      check(e, "H5Dwrite");
      at = end;
    });
    write_state(out);
    out.finish();
    if (at != state_size)
      throw std::logic_error("final state: counted " + std::to_string(state_size) + " bytes, wrote " + std::to_string(at));
    write_array_attr(d, "version", H5T_NATIVE_INT, std::vector<int>{static_cast<int>(StateWriter::kVersion)});
    write_string_attr(d, "format", "COLONYST");
  } catch (...) {
    H5Dclose(d); H5Gclose(g);
    throw;
  }
  H5Dclose(d); H5Gclose(g);
}

void ResultWriter::write_parent(const std::string& file, const std::string& job, std::int64_t step, double time) {
  hid_t g = make_group(static_cast<hid_t>(file_), "parameters/parent");
  write_string_attr(g, "file", file);
  if (!job.empty()) write_string_attr(g, "job", job);
  write_array_attr(g, "step", H5T_NATIVE_INT64, std::vector<std::int64_t>{step});
  write_array_attr(g, "time", H5T_NATIVE_DOUBLE, std::vector<double>{time});
  H5Gclose(g);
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
  // Every frame is written twice: to the file and to its journal.
  constexpr std::size_t kMargin = 256 * 1024;
  struct statvfs v{};
  if (::statvfs(dir_.c_str(), &v) != 0) return;  // cannot tell: let the write try
  const double free_bytes = static_cast<double>(v.f_bavail) * static_cast<double>(v.f_frsize);
  if (free_bytes < static_cast<double>(2 * bytes + kMargin)) {
    std::ostringstream why;
    why << "cannot write the result: " << 2 * bytes << " bytes needed, " << static_cast<long long>(free_bytes) << " free in "
        << dir_ << " (" << std::strerror(ENOSPC) << ")";
    throw std::runtime_error(why.str());
  }
}

std::int64_t ResultWriter::bytes() const {
  // The journal's length: the frames' bytes as written, the same in a run resumed from a
  // rebuilt file (whose HDF5 layout, and so size, differs) as in one that never stopped.
  return static_cast<std::int64_t>(journal_bytes_);
}

void ResultWriter::commit() {
  wait_checkpoint();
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
  // No checkpoint may outlive the result it led to: a kill right after the rename would
  // otherwise leave one to resume (and redo the end of the run) from.
  for (const char* f : {"checkpoint", "checkpoint.prev", "checkpoint.tmp"}) std::remove((dir_ + "/" + f).c_str());
  if (std::rename(tmp_path_.c_str(), final_path_.c_str()) != 0)
    throw std::runtime_error("cannot rename " + tmp_path_ + " to " + final_path_);
  const std::size_t slash = final_path_.find_last_of('/');
  fsync_dir(slash == std::string::npos ? std::string(".") : final_path_.substr(0, slash + 1));
  committed_ = true;
  keep_ = false;  // the work folder goes with the destructor
}

FinalState read_final_state(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  FinalState out;
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error(path + " is not an HDF5 file");
  auto read_string = [&](const char* name) {
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    if (d < 0) return std::string();
    hid_t t = H5Dget_type(d);
    std::string v(H5Tget_size(t), '\0');
    hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_size(mt, v.size());
    H5Dread(d, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    H5Tclose(mt); H5Tclose(t); H5Dclose(d);
    while (!v.empty() && v.back() == '\0') v.pop_back();
    return v;
  };
  out.spec = read_string("/parameters/spec");
  out.resolved_spec = read_string("/parameters/resolved_spec");
  hid_t d = H5Dopen2(f, "/checkpoint/state", H5P_DEFAULT);
  if (d >= 0) {
    hid_t s = H5Dget_space(d);
    const hssize_t n = H5Sget_simple_extent_npoints(s);
    out.state.resize(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
    if (n > 0 && H5Dread(d, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.state.data()) < 0) out.state.clear();
    H5Sclose(s);
    H5Dclose(d);
  }
  if (H5Aexists(f, "status") > 0) {
    hid_t a = H5Aopen(f, "status", H5P_DEFAULT);
    hid_t t = H5Aget_type(a);
    std::string v(H5Tget_size(t), '\0');
    H5Aread(a, t, v.data());
    while (!v.empty() && v.back() == '\0') v.pop_back();
    out.status = v;
    H5Tclose(t); H5Aclose(a);
  }
  H5Fclose(f);
  if (out.resolved_spec.empty()) throw std::runtime_error(path + " is not a colony result file (no /parameters/resolved_spec)");
  return out;
}

}  // namespace colony
