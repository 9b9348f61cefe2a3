#include "engine/output/state_archive.hpp"

#include <zlib.h>

#include <algorithm>

namespace colony {

namespace {

constexpr char kMagic[8] = {'C', 'O', 'L', 'O', 'N', 'Y', 'S', 'T'};
constexpr std::size_t kSinkPiece = std::size_t{1} << 20;  // a sinking writer's buffer

template <class T>
void append(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}

template <class T>
T read(const std::string& s, std::size_t& at, std::size_t end) {
  if (at + sizeof(T) > end) throw StateError("checkpoint state: truncated");
  T v;
  std::memcpy(&v, s.data() + at, sizeof v);
  at += sizeof v;
  return v;
}

}  // namespace

std::uint32_t crc32_of(const char* data, std::size_t n, std::uint32_t crc) {
  uLong c = crc;
  // crc32 takes at most a uInt at a time.
  for (std::size_t at = 0; at < n;) {
    const uInt k = static_cast<uInt>(std::min<std::size_t>(n - at, 1u << 30));
    c = crc32(c, reinterpret_cast<const Bytef*>(data + at), k);
    at += k;
  }
  return static_cast<std::uint32_t>(c);
}

StateWriter::StateWriter(std::size_t reserve) {
  out_.reserve(reserve + 64);
  out_.append(kMagic, sizeof kMagic);
  append(out_, kVersion);
  counted_ = out_.size();
}

StateWriter::StateWriter(Sink sink) : sink_(std::move(sink)) {
  out_.reserve(kSinkPiece + 64);
  out_.append(kMagic, sizeof kMagic);
  append(out_, kVersion);
  counted_ = out_.size();
}

void StateWriter::flush() {
  if (out_.empty()) return;
  crc_ = crc32_of(out_.data(), out_.size(), crc_);
  sink_(out_.data(), out_.size());
  out_.clear();
}

StateWriter StateWriter::counting() {
  StateWriter w;
  w.counting_ = true;
  w.out_.clear();
  w.out_.shrink_to_fit();
  return w;
}

void StateWriter::section(const char* name, std::uint8_t kind, std::uint32_t size, std::uint64_t count, const void* data) {
  const std::size_t n = std::strlen(name);
  counted_ += sizeof(std::uint16_t) + n + sizeof kind + sizeof size + sizeof count + static_cast<std::size_t>(size) * count;
  if (counting_) return;
  append(out_, static_cast<std::uint16_t>(n));
  out_.append(name, n);
  append(out_, kind);
  append(out_, size);
  append(out_, count);
  const std::size_t bytes = static_cast<std::size_t>(size) * count;
  if (!sink_) {
    if (count > 0) out_.append(static_cast<const char*>(data), bytes);
    return;
  }
  if (bytes >= kSinkPiece / 2) {  // straight from the caller's memory
    flush();
    crc_ = crc32_of(static_cast<const char*>(data), bytes, crc_);
    sink_(static_cast<const char*>(data), bytes);
    return;
  }
  if (count > 0) out_.append(static_cast<const char*>(data), bytes);
  if (out_.size() >= kSinkPiece) flush();
}

std::string StateWriter::finish() {
  if (counting_) throw StateError("a counting state writer has no bytes to finish");
  if (sink_) {
    flush();
    const std::uint32_t crc = crc_;
    sink_(reinterpret_cast<const char*>(&crc), sizeof crc);
    return {};
  }
  append(out_, crc32_of(out_.data(), out_.size()));
  return std::move(out_);
}

StateReader::StateReader(std::string bytes) : in_(std::move(bytes)) {
  if (in_.size() < sizeof kMagic + 8 || std::memcmp(in_.data(), kMagic, sizeof kMagic) != 0)
    throw StateError("checkpoint state: not a colony state (bad magic)");
  end_ = in_.size() - 4;
  std::uint32_t stored;
  std::memcpy(&stored, in_.data() + end_, 4);
  if (crc32_of(in_.data(), end_) != stored) throw StateError("checkpoint state: checksum mismatch (the state is damaged)");
  at_ = sizeof kMagic;
  const auto version = read<std::uint32_t>(in_, at_, end_);
  if (version != StateWriter::kVersion)
    throw StateError("checkpoint state: version " + std::to_string(version) + ", this build reads version " +
                     std::to_string(StateWriter::kVersion));
}

StateReader::Section StateReader::next(const char* name, std::uint8_t kind, std::uint32_t size) {
  const auto n = read<std::uint16_t>(in_, at_, end_);
  if (at_ + n > end_) throw StateError("checkpoint state: truncated");
  const std::string got(in_.data() + at_, n);
  at_ += n;
  if (got != name) throw StateError("checkpoint state: expected section " + std::string(name) + ", found " + got);
  const auto k = read<std::uint8_t>(in_, at_, end_);
  const auto s = read<std::uint32_t>(in_, at_, end_);
  const auto count = read<std::uint64_t>(in_, at_, end_);
  if (k != kind || s != size)
    throw StateError("checkpoint state: section " + got + " has another shape (kind " + std::to_string(k) + ", element size " +
                     std::to_string(s) + ")");
  if (count > (end_ - at_) / std::max<std::uint32_t>(size, 1)) throw StateError("checkpoint state: section " + got + " is truncated");
  Section out{in_.data() + at_, count};
  at_ += size * count;
  return out;
}

void StateReader::done() const {
  if (at_ != end_) throw StateError("checkpoint state: sections left unread (written by another kind of model?)");
}

}  // namespace colony
