#include "tests/support/h5_compare.hpp"

#include <hdf5.h>

#include <stdexcept>

namespace colony::test {

namespace {

struct Visit {
  std::vector<std::string> datasets;
};

herr_t collect(hid_t, const char* name, const H5O_info_t* info, void* data) {
  if (info->type == H5O_TYPE_DATASET) static_cast<Visit*>(data)->datasets.push_back(std::string("/") + name);
  return 0;
}

std::vector<char> raw(hid_t file, const std::string& path, std::string& type_desc) {
  hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  if (d < 0) throw std::runtime_error("no dataset " + path);
  hid_t t = H5Dget_type(d);
  hid_t s = H5Dget_space(d);
  const hssize_t n = H5Sget_simple_extent_npoints(s);
  const size_t sz = H5Tget_size(t);
  int rank = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> dims(rank > 0 ? rank : 1, 1);
  if (rank > 0) H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  type_desc = std::to_string(sz) + ":";
  for (auto x : dims) type_desc += std::to_string(x) + ",";
  std::vector<char> buf(static_cast<size_t>(n) * sz);
  if (n > 0) H5Dread(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
  H5Sclose(s); H5Tclose(t); H5Dclose(d);
  return buf;
}

hid_t open_ro(const std::string& f) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (h < 0) throw std::runtime_error("cannot open " + f);
  return h;
}

}  // namespace

std::string compare_h5(const std::string& a, const std::string& b, const std::string& skip) {
  hid_t fa = open_ro(a), fb = open_ro(b);
  Visit va, vb;
  H5Ovisit2(fa, H5_INDEX_NAME, H5_ITER_INC, collect, &va, H5O_INFO_BASIC);
  H5Ovisit2(fb, H5_INDEX_NAME, H5_ITER_INC, collect, &vb, H5O_INFO_BASIC);
  auto drop = [&](std::vector<std::string>& v) {
    std::vector<std::string> out;
    for (auto& s : v)
      if (s.rfind(skip, 0) != 0) out.push_back(s);
    v = out;
  };
  drop(va.datasets);
  drop(vb.datasets);
  std::string diff;
  if (va.datasets != vb.datasets) diff = "different dataset lists";
  for (std::size_t k = 0; diff.empty() && k < va.datasets.size(); ++k) {
    std::string ta, tb;
    const auto ra = raw(fa, va.datasets[k], ta), rb = raw(fb, va.datasets[k], tb);
    if (ta != tb) diff = va.datasets[k] + ": shape differs";
    else if (ra != rb) diff = va.datasets[k] + ": values differ";
  }
  H5Fclose(fa);
  H5Fclose(fb);
  if (diff.empty()) {
    for (const char* attr : {"status", "message"})
      if (read_root_attr(a, attr) != read_root_attr(b, attr)) diff = std::string("root attribute ") + attr + " differs";
  }
  return diff;
}

std::vector<double> read_doubles(const std::string& file, const std::string& path) {
  hid_t f = open_ro(file);
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) { H5Fclose(f); throw std::runtime_error("no dataset " + path); }
  hid_t s = H5Dget_space(d);
  std::vector<double> v(static_cast<size_t>(H5Sget_simple_extent_npoints(s)));
  if (!v.empty()) H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s); H5Dclose(d); H5Fclose(f);
  return v;
}

std::vector<long long> read_ints(const std::string& file, const std::string& path) {
  hid_t f = open_ro(file);
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) { H5Fclose(f); throw std::runtime_error("no dataset " + path); }
  hid_t s = H5Dget_space(d);
  std::vector<long long> v(static_cast<size_t>(H5Sget_simple_extent_npoints(s)));
  if (!v.empty()) H5Dread(d, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s); H5Dclose(d); H5Fclose(f);
  return v;
}

std::vector<unsigned long long> dataset_dims(const std::string& file, const std::string& path) {
  hid_t f = open_ro(file);
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) { H5Fclose(f); throw std::runtime_error("no dataset " + path); }
  hid_t s = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> dims(rank > 0 ? rank : 0);
  if (rank > 0) H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  H5Sclose(s); H5Dclose(d); H5Fclose(f);
  return {dims.begin(), dims.end()};
}

std::string read_string(const std::string& file, const std::string& path) {
  hid_t f = open_ro(file);
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) { H5Fclose(f); throw std::runtime_error("no dataset " + path); }
  hid_t t = H5Dget_type(d);
  std::string s(H5Tget_size(t), '\0');
  H5Dread(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data());
  H5Tclose(t); H5Dclose(d); H5Fclose(f);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::string read_root_attr(const std::string& file, const std::string& name) {
  hid_t f = open_ro(file);
  hid_t a = H5Aopen(f, name.c_str(), H5P_DEFAULT);
  if (a < 0) { H5Fclose(f); return ""; }
  hid_t t = H5Aget_type(a);
  std::string s(H5Tget_size(t), '\0');
  H5Aread(a, t, s.data());
  H5Tclose(t); H5Aclose(a); H5Fclose(f);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

bool exists(const std::string& file, const std::string& path) {
  hid_t f = open_ro(file);
  const bool e = H5Lexists(f, path.c_str(), H5P_DEFAULT) > 0;
  H5Fclose(f);
  return e;
}

}  // namespace colony::test
