// Test helpers for result files: compare two files dataset by dataset (bit for bit), and read
// datasets and attributes back.
#pragma once

#include <string>
#include <vector>

namespace colony::test {

// Empty when every dataset and root attribute outside `skip_prefix` is byte-identical; else
// the first difference.
std::string compare_h5(const std::string& a, const std::string& b, const std::string& skip_prefix = "/timing");

std::vector<double> read_doubles(const std::string& file, const std::string& dataset);
std::vector<long long> read_ints(const std::string& file, const std::string& dataset);
std::vector<unsigned long long> dataset_dims(const std::string& file, const std::string& dataset);
std::string read_string(const std::string& file, const std::string& dataset);
std::string read_root_attr(const std::string& file, const std::string& name);
bool exists(const std::string& file, const std::string& path);

}  // namespace colony::test
