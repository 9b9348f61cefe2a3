#include "results/h5file.hpp"

#include <hdf5.h>

#include <stdexcept>

namespace colony::results {

H5File::H5File(const std::string& path) : path_(path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // The close degree the engine's writer uses: a file still being written in this process (a
  // running job's result) can then be opened too, sharing HDF5's open file (any other degree
  // is refused). Closing this handle leaves the writer's objects alone.
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fclose_degree(fapl, H5F_CLOSE_STRONG);
  id_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  if (id_ < 0) throw std::runtime_error("cannot open " + path);
}

H5File::~H5File() {
  if (id_ >= 0) H5Fclose(id_);
}

bool H5File::has(const std::string& dataset) const {
  return H5Lexists(id_, dataset.c_str(), H5P_DEFAULT) > 0 && H5Oexists_by_name(id_, dataset.c_str(), H5P_DEFAULT) > 0;
}

std::vector<std::size_t> H5File::dims(const std::string& dataset) const {
  hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error(path_ + ": no dataset " + dataset);
  hid_t s = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> h(rank);
  H5Sget_simple_extent_dims(s, h.data(), nullptr);
  H5Sclose(s);
  H5Dclose(d);
  return {h.begin(), h.end()};
}

std::vector<double> H5File::doubles(const std::string& dataset) const {
  hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error(path_ + ": no dataset " + dataset);
  hid_t s = H5Dget_space(d);
  const hssize_t n = H5Sget_simple_extent_npoints(s);
  std::vector<double> v(static_cast<std::size_t>(n));
  if (n > 0 && H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw std::runtime_error(path_ + ": cannot read " + dataset);
  H5Sclose(s);
  H5Dclose(d);
  return v;
}

template <class T>
std::vector<T> H5File::read_frame(const std::string& dataset, std::size_t f, long long mem_type) const {
  hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error(path_ + ": no dataset " + dataset);
  hid_t s = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> dim(rank), start(rank, 0), count(rank);
  H5Sget_simple_extent_dims(s, dim.data(), nullptr);
  if (f >= dim[0]) throw std::runtime_error(path_ + ": " + dataset + " has no frame " + std::to_string(f));
  start[0] = f;
  count = dim;
  count[0] = 1;
  H5Sselect_hyperslab(s, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  hssize_t n = 1;
  for (int k = 1; k < rank; ++k) n *= static_cast<hssize_t>(dim[k]);
  std::vector<T> v(static_cast<std::size_t>(n));
  hid_t m = H5Screate_simple(rank, count.data(), nullptr);
  if (n > 0 && H5Dread(d, mem_type, m, s, H5P_DEFAULT, v.data()) < 0)
    throw std::runtime_error(path_ + ": cannot read " + dataset);
  H5Sclose(m);
  H5Sclose(s);
  H5Dclose(d);
  return v;
}

std::vector<double> H5File::frame(const std::string& dataset, std::size_t f) const {
  return read_frame<double>(dataset, f, H5T_NATIVE_DOUBLE);
}

std::vector<long long> H5File::int_frame(const std::string& dataset, std::size_t f) const {
  return read_frame<long long>(dataset, f, H5T_NATIVE_LLONG);
}

bool H5File::has_attr(const std::string& object, const std::string& name) const {
  return has(object) && H5Aexists_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT) > 0;
}

namespace {

// A string of stored type t (fixed-size or variable-length), read by read(memory type, buffer).
template <class Read>
std::string read_string(hid_t t, Read read) {
  if (H5Tis_variable_str(t) > 0) {
    char* p = nullptr;
    hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_size(mt, H5T_VARIABLE);
    read(mt, static_cast<void*>(&p));
    std::string out = p ? p : "";
    H5free_memory(p);
    H5Tclose(mt);
    return out;
  }
  std::string buf(H5Tget_size(t), '\0');
  read(t, static_cast<void*>(buf.data()));
  return buf.c_str();
}

}  // namespace

std::string H5File::string_attr(const std::string& object, const std::string& name) const {
  hid_t a = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw std::runtime_error(path_ + ": no attribute " + object + "@" + name);
  hid_t t = H5Aget_type(a);
  const std::string out = read_string(t, [&](hid_t mt, void* buf) { H5Aread(a, mt, buf); });
  H5Tclose(t);
  H5Aclose(a);
  return out;
}

std::vector<double> H5File::double_attr(const std::string& object, const std::string& name) const {
  hid_t a = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw std::runtime_error(path_ + ": no attribute " + object + "@" + name);
  hid_t s = H5Aget_space(a);
  std::vector<double> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
  H5Aread(a, H5T_NATIVE_DOUBLE, v.data());
  H5Sclose(s);
  H5Aclose(a);
  return v;
}

std::string H5File::string_dataset(const std::string& dataset) const {
  hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error(path_ + ": no dataset " + dataset);
  hid_t t = H5Dget_type(d);
  const std::string out = read_string(t, [&](hid_t mt, void* buf) { H5Dread(d, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf); });
  H5Tclose(t);
  H5Dclose(d);
  return out;
}

}  // namespace colony::results
