// Streaming files from disk without ever reading them whole, and without ever leaving the
// directory they belong to.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "server/http_api.hpp"
#include "server/http_front.hpp"

namespace colony::server {

namespace {

struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  ~Fd() { if (fd >= 0) ::close(fd); }
};

bool plain_name(const std::string& name) {
  if (name.empty() || name.size() > 128 || name == "." || name == "..") return false;
  for (char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
                    ch == '.' || ch == '_' || ch == '-';
    if (!ok) return false;
  }
  return name.find("..") == std::string::npos;
}

}  // namespace

bool serve_file(const std::string& dir, const std::string& name, const std::string& content_type,
                const httplib::Request& req, httplib::Response& res, const std::string& download_name) {
  if (!plain_name(name)) return false;
  // The directory itself must not be a symlink either (a job folder replaced by a link).
  struct stat ds{};
  if (::lstat(dir.c_str(), &ds) != 0 || !S_ISDIR(ds.st_mode)) return false;
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (dfd < 0) return false;
  const int fd = ::openat(dfd, name.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  ::close(dfd);
  if (fd < 0) return false;
  auto file = std::make_shared<Fd>(fd);
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) return false;
  const auto size = static_cast<std::size_t>(st.st_size);
  res.set_header("Accept-Ranges", "bytes");
  if (!download_name.empty())
    res.set_header("Content-Disposition", "attachment; filename=\"" + download_name + "\"");
  // Ranges are answered here in full, not by httplib 0.11, which served a suffix range longer
  // than the file ("bytes=-N", N >= size) as the file minus its first byte and gave the parts of
  // a multi-range answer a total length of 0. A syntactically invalid Range header never gets
  // here (the front drops it: served whole, as RFC 9110 says).
  // The ranges as the front let them through (valid_range_header), parsed here: httplib's own
  // parse is cleared before routing, so that no JSON answer is ever sliced by a Range header.
  std::vector<std::pair<long long, long long>> ranges;  // first or -1 (suffix), last or -1 (open)
  if (req.has_header("Range") && valid_range_header(req.get_header_value("Range"))) {
    std::string v = req.get_header_value("Range");
    v = v.substr(v.find('=') + 1);
    std::size_t start = 0;
    while (start <= v.size()) {
      const std::size_t comma = v.find(',', start);
      std::string spec = v.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      spec.erase(0, spec.find_first_not_of(" \t"));
      spec.erase(spec.find_last_not_of(" \t") + 1);
      const std::size_t dash = spec.find('-');
      const std::string a = spec.substr(0, dash), b = spec.substr(dash + 1);
      ranges.emplace_back(a.empty() ? -1 : std::stoll(a), b.empty() ? -1 : std::stoll(b));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  }
  std::vector<std::pair<std::size_t, std::size_t>> parts;  // [first, last], satisfiable ones only
  for (const auto& [first, last] : ranges) {
    if (first < 0) {  // "bytes=-N": the last N bytes, the whole file when N >= size
      if (last <= 0 || size == 0) continue;
      const std::size_t n = std::min(size, static_cast<std::size_t>(last));
      parts.emplace_back(size - n, size - 1);
    } else if (static_cast<std::size_t>(first) < size) {
      const std::size_t l = last < 0 ? size - 1 : std::min(size - 1, static_cast<std::size_t>(last));
      parts.emplace_back(static_cast<std::size_t>(first), l);
    }
  }
  const bool ranged = !ranges.empty();
  if (ranged && parts.empty()) {
    res.set_header("Content-Range", "bytes */" + std::to_string(size));
    write_problem(res, 416, "urn:colony:problem:range-not-satisfiable", "Range Not Satisfiable",
                  "the file has " + std::to_string(size) + " bytes");
    return true;
  }
  // The body as segments: literal text (multipart headers) or byte ranges of the file.
  struct Segment {
    std::string text;
    std::size_t first = 0, length = 0;  // file bytes when text is empty
    std::size_t size() const { return text.empty() ? length : text.size(); }
  };
  auto segments = std::make_shared<std::vector<Segment>>();
  std::string type = content_type;
  if (!ranged) {
    segments->push_back({"", 0, size});
  } else if (parts.size() == 1) {
    res.status = 206;
    res.set_header("Content-Range", "bytes " + std::to_string(parts[0].first) + "-" + std::to_string(parts[0].second) + "/" +
                                        std::to_string(size));
    segments->push_back({"", parts[0].first, parts[0].second - parts[0].first + 1});
  } else {
    res.status = 206;
    const std::string boundary = "colonyd-byteranges-" + std::to_string(size) + "-" + std::to_string(parts.size());
    type = "multipart/byteranges; boundary=" + boundary;
    for (const auto& [a, b] : parts) {
      segments->push_back({"--" + boundary + "\r\nContent-Type: " + content_type + "\r\nContent-Range: bytes " +
                               std::to_string(a) + "-" + std::to_string(b) + "/" + std::to_string(size) + "\r\n\r\n",
                           0, 0});
      segments->push_back({"", a, b - a + 1});
      segments->push_back({"\r\n", 0, 0});
    }
    segments->push_back({"--" + boundary + "--\r\n", 0, 0});
  }
  std::size_t total = 0;
  for (const auto& seg : *segments) total += seg.size();
  if (total == 0) {  // httplib would call a provider of length 0 for ever
    res.set_content("", type);
    return true;
  }
  res.set_content_provider(total, type, [file, segments](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
    // 256 KiB at a time: memory stays flat whatever the file size.
    std::vector<char> buf(256 * 1024);
    std::size_t at = 0;  // where the current segment starts in the body
    for (const Segment& seg : *segments) {
      const std::size_t n = seg.size();
      if (length == 0) break;
      if (offset >= at + n) { at += n; continue; }
      std::size_t from = offset - at;
      const std::size_t take = std::min(n - from, length);
      if (!seg.text.empty()) {
        if (!sink.write(seg.text.data() + from, take)) return false;
      } else {
        for (std::size_t left = take; left > 0;) {
          const std::size_t want = std::min(left, buf.size());
          const ssize_t got = ::pread(file->fd, buf.data(), want, static_cast<off_t>(seg.first + from));
          if (got <= 0) return false;
          if (!sink.write(buf.data(), static_cast<std::size_t>(got))) return false;
          from += static_cast<std::size_t>(got);
          left -= static_cast<std::size_t>(got);
        }
      }
      offset += take;
      length -= take;
      at += n;
    }
    return true;
  });
  return true;
}

}  // namespace colony::server
