// The binary form of a model's state (checkpoints, docs/ARCHITECTURE.md): named sections in a
// fixed order, each with its element size and count, then a CRC-32 of everything before it.
//
//   "COLONYST" | u32 version | sections... | u32 crc32
//   section:  u16 name length | name | u8 kind (0 scalar, 1 vector) | u32 element size | u64 count | bytes
//
// Values are stored as their bytes (this machine's doubles and integers, exactly; a struct only
// if it has no padding, whose bytes are whatever the heap held): a state is
// read back by the same build on the same kind of machine (the engine's results are
// bit-reproducible per build, not across builds). The reader checks the magic, the version, the
// checksum and every section's name, kind and element size, and says which one is wrong.
#pragma once

#include <cstdint>
#include <cstring>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace colony {

class StateError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// CRC-32 (zlib's) of n bytes, continuing from `crc` (0 to start).
std::uint32_t crc32_of(const char* data, std::size_t n, std::uint32_t crc = 0);

class StateWriter {
 public:
  static constexpr std::uint32_t kVersion = 3;  // 2: the frozen archive; 3: list.ref_drift
  // reserve: the size in bytes it will have (a counting writer's size()), so that a large
  // state is built in one allocation, not copied again and again (and held twice) as it grows.
  explicit StateWriter(std::size_t reserve = 0);
  // A writer that hands its bytes, in order, to sink and keeps none: pieces of 1-1.5 MiB, a
  // large section's data in one piece straight from where it lies. A state of any size is then
  // written to a file without being held in memory (a 1e7-cell state is ~1 GB). finish() hands
  // over the checksum last and returns "". An exception from sink leaves the writer spent.
  using Sink = std::function<void(const char* data, std::size_t n)>;
  explicit StateWriter(Sink sink);
  // A writer that only counts: the same calls, no bytes kept; size() is then what finish() of a
  // writer given the same calls returns.
  static StateWriter counting();
  std::size_t size() const { return counted_ + 4; }
  template <class T>
  void put(const char* name, const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    section(name, 0, sizeof(T), 1, &v);
  }
  template <class T>
  void put(const char* name, const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    section(name, 1, sizeof(T), v.size(), v.data());
  }
  // The same call on a writer and a reader (StateReader::io): one list of fields serves both,
  // so a save and its load cannot drift apart.
  // A string as a vector of bytes (another archive, a JSON text), without a copy.
  void bytes(const char* name, const std::string& v) { section(name, 1, 1, v.size(), v.data()); }
  template <class T>
  void io(const char* name, const T& v) { put(name, v); }
  // The bytes with their checksum (a sinking writer: "", the bytes went to its sink); the writer
  // is spent.
  std::string finish();

 private:
  void section(const char* name, std::uint8_t kind, std::uint32_t size, std::uint64_t count, const void* data);
  void flush();  // a sinking writer: out_ to the sink
  std::string out_;
  Sink sink_;
  std::uint32_t crc_ = 0;  // a sinking writer: of the bytes handed over so far
  bool counting_ = false;
  std::size_t counted_ = 0;  // bytes so far (both kinds of writer), without the checksum
};

class StateReader {
 public:
  // Throws StateError for a wrong magic or version, a truncated state or a bad checksum.
  explicit StateReader(std::string bytes);
  template <class T>
  void get(const char* name, T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const Section s = next(name, 0, sizeof(T));
    if (s.count != 1) throw StateError("checkpoint state: section " + std::string(name) + " is not one value");
    std::memcpy(&v, s.data, sizeof(T));
  }
  template <class T>
  void get(const char* name, std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const Section s = next(name, 1, sizeof(T));
    v.resize(s.count);
    if (s.count > 0) std::memcpy(v.data(), s.data, s.count * sizeof(T));
  }
  void bytes(const char* name, std::string& v) {
    const Section s = next(name, 1, 1);
    v.assign(s.data, s.count);
  }
  template <class T>
  void io(const char* name, T& v) { get(name, v); }
  // Throws unless every section was read.
  void done() const;
  // The bytes it was given (checked), back.
  std::string release() && { return std::move(in_); }

 private:
  struct Section {
    const char* data;
    std::uint64_t count;
  };
  Section next(const char* name, std::uint8_t kind, std::uint32_t size);
  std::string in_;
  std::size_t at_ = 0, end_ = 0;
};

}  // namespace colony
