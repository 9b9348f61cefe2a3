// Reading result files back: the generic HDF5 side (datasets, frames, attributes). What the
// validation, the pictures and the XDMF sidecar read, from what a user downloads.
#pragma once

#include <string>
#include <vector>

namespace colony::results {

class H5File {
 public:
  explicit H5File(const std::string& path);
  ~H5File();
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;

  bool has(const std::string& dataset) const;
  bool has_attr(const std::string& object, const std::string& name) const;
  // All values of a dataset, flattened; dims() its shape.
  std::vector<double> doubles(const std::string& dataset) const;
  std::vector<std::size_t> dims(const std::string& dataset) const;
  // Row `frame` of a (frame, n[, k]) dataset, flattened (n x k values).
  std::vector<double> frame(const std::string& dataset, std::size_t frame) const;
  // The same rows, as integers (ids, flags).
  std::vector<long long> int_frame(const std::string& dataset, std::size_t frame) const;
  const std::string& path() const { return path_; }
  std::string string_attr(const std::string& object, const std::string& name) const;
  std::vector<double> double_attr(const std::string& object, const std::string& name) const;
  std::string string_dataset(const std::string& dataset) const;
  // The observable's time series: /observables/NAME/time and /value.
  std::vector<double> series_time(const std::string& name) const { return doubles("/observables/" + name + "/time"); }
  std::vector<double> series(const std::string& name) const { return doubles("/observables/" + name + "/value"); }

 private:
  template <class T>
  std::vector<T> read_frame(const std::string& dataset, std::size_t frame, long long mem_type) const;
  long long id_ = -1;
  std::string path_;
};

}  // namespace colony::results
