// Streaming files from disk without ever reading them whole, and without ever leaving the
// directory they belong to.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <memory>
#include <vector>

#include "server/http_api.hpp"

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
  // httplib (0.11) serves the ranges it parsed but neither rejects those past the end nor
  // clamps an end past the last byte: do both here (on the request it will read them from).
  auto& ranges = const_cast<httplib::Request&>(req).ranges;
  for (auto& [first, last] : ranges)
    if (size > 0 && last >= static_cast<ssize_t>(size)) last = static_cast<ssize_t>(size) - 1;
  for (const auto& [first, last] : ranges) {
    const bool suffix = first < 0;  // "bytes=-N": the last N bytes
    if ((!suffix && static_cast<std::size_t>(first) >= size) || (suffix && (last <= 0 || size == 0)) ||
        (!suffix && last >= 0 && last < first)) {
      ranges.clear();  // the problem body goes out whole
      res.set_header("Content-Range", "bytes */" + std::to_string(size));
      write_problem(res, 416, "urn:colony:problem:range-not-satisfiable", "Range Not Satisfiable",
                    "the file has " + std::to_string(size) + " bytes");
      return true;
    }
  }
  if (!download_name.empty())
    res.set_header("Content-Disposition", "attachment; filename=\"" + download_name + "\"");
  res.set_content_provider(size, content_type,
                           [file](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
                             // 256 KiB at a time: memory stays flat whatever the file size.
                             std::vector<char> buf(std::min<std::size_t>(length, 256 * 1024));
                             while (length > 0) {
                               const std::size_t want = std::min(length, buf.size());
                               const ssize_t got = ::pread(file->fd, buf.data(), want, static_cast<off_t>(offset));
                               if (got <= 0) return false;
                               if (!sink.write(buf.data(), static_cast<std::size_t>(got))) return false;
                               offset += static_cast<std::size_t>(got);
                               length -= static_cast<std::size_t>(got);
                             }
                             return true;
                           });
  return true;
}

}  // namespace colony::server
