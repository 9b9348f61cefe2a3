// The daemon against hostile but valid-looking traffic, each case one defect an adversarial probe
// found (issue 27), on 127.0.0.1 with bounded counts and times. Raw sockets where a well-behaved
// client library would not send the bytes.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/server/daemon.hpp"

namespace colony::test {
namespace {

using nlohmann::json;

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

void send_all(int fd, const std::string& s) {
  for (std::size_t off = 0; off < s.size();) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += static_cast<std::size_t>(n);
  }
}

// Everything the server sends until it closes the connection (or the timeout).
std::string read_until_close(int fd, double timeout_s) {
  std::string out;
  const double until = now_s() + timeout_s;
  char buf[65536];
  while (now_s() < until) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

// One raw request on a fresh connection: the whole answer (the request asks to close).
std::string raw(const Daemon& d, const std::string& request, double timeout_s = 10) {
  const int fd = connect_to(d.port());
  if (fd < 0) return "";
  send_all(fd, request);
  std::string r = read_until_close(fd, timeout_s);
  ::close(fd);
  return r;
}

int status_of(const std::string& response) {
  return response.size() > 12 && response.rfind("HTTP/1.", 0) == 0 ? std::stoi(response.substr(9, 3)) : -1;
}

std::string body_of(const std::string& response) {
  const auto p = response.find("\r\n\r\n");
  return p == std::string::npos ? "" : response.substr(p + 4);
}

std::string header_of(const std::string& response, const std::string& name) {
  const std::string head = response.substr(0, response.find("\r\n\r\n"));
  std::string lower_head = head;
  for (char& c : lower_head) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::string key = "\r\n" + name + ":";
  for (char& c : key) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto p = lower_head.find(key);
  if (p == std::string::npos) return "";
  const auto from = p + key.size();
  const auto end = head.find("\r\n", from);
  std::string v = head.substr(from, end - from);
  v.erase(0, v.find_first_not_of(' '));
  return v;
}

// The slowest of `n` GET /health answers, `pause_ms` apart (each must be 200).
double worst_health_seconds(const Daemon& d, int n, int pause_ms) {
  double worst = 0;
  for (int k = 0; k < n; ++k) {
    const double t = now_s();
    auto r = d.get("/health");
    worst = std::max(worst, now_s() - t);
    EXPECT_TRUE(r && r->status == 200);
    std::this_thread::sleep_for(std::chrono::milliseconds(pause_ms));
  }
  return worst;
}

TEST(Hostile, DeeplyNestedJsonIsA400NotACrash) {
  Daemon d({"--workers", "1", "--max-body-bytes", "262144"});
  // 70,000 levels in 140 KB inside `derived`: crashed colonyd with a stack overflow.
  const std::string body = "{\"derived\": " + std::string(70000, '[') + std::string(70000, ']') + "}";
  auto r = d.post_json("/processes/strip2d/execution", body);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400) << r->body;
  EXPECT_NE(r->body.find("nested deeper than"), std::string::npos) << r->body;
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 0u);
  EXPECT_TRUE(d.get("/health"));  // still alive
}

TEST(Hostile, NumbersADoubleCannotHoldAre400NamingTheField) {
  Daemon d({"--workers", "1"});
  for (const char* n : {"1e309", "1e400", "-1e999"}) {
    auto r = d.post_json("/processes/strip2d/execution", std::string("{\"params\": {\"phi\": ") + n + "}}");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << n << ": " << r->body;
    EXPECT_EQ(json::parse(r->body).value("field", ""), "params.phi") << r->body;
  }
}

TEST(Hostile, AnIntervalTooShortToHonourIsRefusedAndCancelWorksOnLongRuns) {
  Daemon d({"--workers", "1"});
  auto r = d.post_json("/processes/strip2d/execution", R"({"output": {"metrics_interval": 1e-300}})");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_EQ(json::parse(r->body).value("field", ""), "output.metrics_interval") << r->body;
  // A short interval on a long run: the job samples (nearly) every step and can be cancelled.
  json spec = long_strip_spec(5.0);
  spec["output"] = {{"metrics_interval", 1e-5}, {"snapshot_interval", 0.5}};
  const std::string id = d.submit("strip2d", spec);
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(d.del("/jobs/" + id));
  EXPECT_EQ(d.wait_final(id, 30)["status"], "dismissed");
  EXPECT_EQ(d.terminate(30), 0);  // SIGTERM still stops the daemon
}

TEST(Hostile, SlowHeadersCannotStarveHealth) {
  Daemon d({"--workers", "1"});
  // 120 connections sending one header byte every 0.5 s (each byte reset httplib's read timeout
  // and each connection held a pool thread: 100 froze every endpoint).
  constexpr int kSlow = 120;
  std::vector<int> fds;
  for (int i = 0; i < kSlow; ++i) {
    const int fd = connect_to(d.port());
    ASSERT_GE(fd, 0);
    send_all(fd, "GET /health HTTP/1.1\r\nHost: x\r\n");
    fds.push_back(fd);
  }
  std::atomic<bool> stop{false};
  std::thread drip([&] {
    for (int round = 0; round < 12 && !stop; ++round) {
      for (int fd : fds) send_all(fd, "X");
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const double worst = worst_health_seconds(d, 20, 100);
  stop = true;
  drip.join();
  EXPECT_LT(worst, 0.1) << "/health took " << worst << " s beside " << kSlow << " slow clients";
  for (int fd : fds) ::close(fd);
}

TEST(Hostile, StalledEventStreamsAndAStreamFloodCannotStarveHealth) {
  Daemon d({"--workers", "1", "--max-streams", "16", "--heartbeat-seconds", "0.05"});
  const std::string id = d.submit("strip2d", long_strip_spec(5.0));
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  // 16 readers that never read (their streams fill the socket buffers and stall), then a flood
  // of 150 more stream requests: the cap answers them 503 at once.
  std::vector<int> stalled;
  for (int i = 0; i < 16; ++i) {
    const int fd = connect_to(d.port());
    ASSERT_GE(fd, 0);
    int small = 4096;
    ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    send_all(fd, "GET /jobs/" + id + "/events HTTP/1.1\r\nHost: x\r\n\r\n");
    stalled.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  std::atomic<int> refused{0};
  std::vector<std::thread> flood;
  for (int t = 0; t < 3; ++t)
    flood.emplace_back([&] {
      for (int i = 0; i < 50; ++i)
        if (status_of(raw(d, "GET /jobs/" + id + "/events HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n", 5)) == 503) ++refused;
    });
  const double worst = worst_health_seconds(d, 20, 50);
  for (auto& t : flood) t.join();
  EXPECT_EQ(refused.load(), 150);
  EXPECT_LT(worst, 0.1) << "/health took " << worst << " s beside 16 stalled streams and a flood";
  for (int fd : stalled) ::close(fd);
  d.del("/jobs/" + id);
}

TEST(Hostile, APerJobWallLimitStopsAJobAndSaysWhichLimit) {
  Daemon d({"--workers", "1", "--max-job-seconds", "1"});
  // stop.time 5000 h would run for days; the daemon's wall limit ends it, partial result kept.
  json spec = long_strip_spec(5.0);
  spec["stop"] = {{"time", 5e3}};
  spec["output"] = {{"metrics_interval", 0.1}, {"snapshot_interval", 1.0}};
  const std::string id = d.submit("strip2d", spec);
  const json s = d.wait_final(id, 60);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_NE(s["message"].get<std::string>().find("limit of 1 s of wall time (this server's limits: colonyd --max-cells, --max-job-seconds"),
            std::string::npos) << s.dump();
  auto r = d.get("/jobs/" + id + "/results/result.h5");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  // A spec asking for more than a limit allows is refused before it runs.
  auto over = d.post_json("/processes/radial2d/execution", R"({"stop": {"cells": 20000000}})");
  ASSERT_TRUE(over);
  EXPECT_EQ(over->status, 400);
  EXPECT_EQ(json::parse(over->body).value("field", ""), "stop.cells");
}

TEST(Hostile, AHeadThatNeverEndsIsCutAtItsDeadline) {
  Daemon d({"--workers", "1"});
  const int fd = connect_to(d.port());
  ASSERT_GE(fd, 0);
  send_all(fd, "GET /health HTTP/1.1\r\n");
  const double t0 = now_s();
  std::string got;
  // A header line every second: the whole head is bounded (10 s), not each byte.
  while (now_s() - t0 < 20) {
    send_all(fd, "X-Slow: 1\r\n");
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 1000) > 0) {
      got = read_until_close(fd, 2);
      break;
    }
  }
  const double took = now_s() - t0;
  ::close(fd);
  EXPECT_EQ(status_of(got), 408) << got;
  EXPECT_GT(took, 8.0);
  EXPECT_LT(took, 13.0);
}

TEST(Hostile, ChunkedBodiesCannotBypassTheBodyLimit) {
  Daemon d({"--workers", "1", "--max-body-bytes", "65536"});
  const std::string head = "POST /processes/strip2d/execution HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                           "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
  std::string chunk(60000, ' ');
  std::string body;
  for (int i = 0; i < 4; ++i) body += "ea60\r\n" + chunk + "\r\n";  // 240 KB in 60 KB chunks
  body += "0\r\n\r\n";
  const std::string r = raw(d, head + "{\"seed\": 1" + body);
  EXPECT_EQ(status_of(r), 411) << r.substr(0, 300);
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 0u);
  // A declared length over the limit is refused before its body is read.
  const std::string big = raw(d, "POST /processes/strip2d/execution HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                                 "Content-Length: 209715200\r\n\r\n{");
  EXPECT_EQ(status_of(big), 413) << big;
}

TEST(Hostile, DuplicateOrMalformedContentLengthIsRefused) {
  Daemon d({"--workers", "1"});
  const std::string spec = R"({"stop": {"time": 0.01}})";
  const std::string n = std::to_string(spec.size());
  for (const std::string& cl : {"Content-Length: " + n + "\r\nContent-Length: " + n + "\r\n",
                                "Content-Length: " + n + "\r\nContent-Length: 5\r\n",
                                std::string("Content-Length: +24\r\n"), std::string("Content-Length: 0x18\r\n")}) {
    const std::string r = raw(d, "POST /processes/strip2d/execution HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n" + cl +
                                     "Connection: close\r\n\r\n" + spec);
    EXPECT_EQ(status_of(r), 400) << cl << r;
  }
  EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), 0u);
}

TEST(Hostile, ContentTypeIsAMediaTypeNotAPrefix) {
  Daemon d({"--workers", "1"});
  const std::string spec = short_strip_spec().dump();
  auto post = [&](const std::string& ct) {
    return d.post_json("/processes/strip2d/execution", spec, {{"Content-Type", ct}});
  };
  for (const char* ok : {"application/json", "Application/JSON", "application/json; charset=utf-8", " application/json ;charset=UTF-8"}) {
    auto r = post(ok);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 201) << ok << ": " << r->body;
  }
  for (const char* bad : {"application/jsonp", "text/plain", "multipart/form-data; boundary=x"}) {
    auto r = post(bad);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 415) << bad << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << bad;
    EXPECT_FALSE(r->body.empty()) << bad;
  }
}

TEST(Hostile, TheBearerSchemeIsCaseInsensitive) {
  Daemon d({"--workers", "1", "--token", "s3cret"});
  for (const char* scheme : {"Bearer", "bearer", "BEARER"}) {
    auto r = d.get("/jobs", {{"Authorization", std::string(scheme) + " s3cret"}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << scheme;
  }
  auto wrong = d.get("/jobs", {{"Authorization", "bearer nope"}});
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  auto basic = d.get("/jobs", {{"Authorization", "Basic s3cret"}});
  ASSERT_TRUE(basic);
  EXPECT_EQ(basic->status, 401);
}

TEST(Hostile, RangesFollowRfc9110) {
  Daemon d({"--workers", "1"});
  const std::string id = d.submit("strip2d", short_strip_spec());
  ASSERT_EQ(d.wait_final(id)["status"], "successful");
  const std::string path = "/jobs/" + id + "/results/result.h5";
  auto whole = d.get(path);
  ASSERT_TRUE(whole);
  ASSERT_EQ(whole->status, 200);
  const std::string file = whole->body;
  const std::size_t size = file.size();
  auto range = [&](const std::string& r) { return raw(d, "GET " + path + " HTTP/1.1\r\nHost: x\r\nRange: " + r + "\r\nConnection: close\r\n\r\n"); };
  // A suffix at least the file's length is the whole file (it was the file minus its first byte).
  for (std::size_t n : {size, size + 1000}) {
    const std::string r = range("bytes=-" + std::to_string(n));
    EXPECT_EQ(status_of(r), 206);
    EXPECT_EQ(body_of(r), file);
    EXPECT_EQ(header_of(r, "Content-Range"), "bytes 0-" + std::to_string(size - 1) + "/" + std::to_string(size));
  }
  {
    const std::string r = range("bytes=-10");
    EXPECT_EQ(body_of(r), file.substr(size - 10));
  }
  // Multi-range: each part says the file's real length.
  {
    const std::string r = range("bytes=0-9,20-29");
    EXPECT_EQ(status_of(r), 206);
    const std::string b = body_of(r);
    EXPECT_NE(b.find("Content-Range: bytes 0-9/" + std::to_string(size)), std::string::npos) << b.substr(0, 400);
    EXPECT_NE(b.find("Content-Range: bytes 20-29/" + std::to_string(size)), std::string::npos);
    EXPECT_NE(b.find(file.substr(20, 10)), std::string::npos);
    EXPECT_EQ(header_of(r, "Content-Length"), std::to_string(b.size()));
    EXPECT_NE(header_of(r, "Content-Type").find("multipart/byteranges; boundary="), std::string::npos);
  }
  // Unknown units and malformed ranges are ignored: 200, the whole file.
  for (const char* r : {"items=0-5", "bytes=5-3", "bytes=abc", "bytes="}) {
    const std::string resp = range(r);
    EXPECT_EQ(status_of(resp), 200) << r;
    EXPECT_EQ(body_of(resp).size(), size) << r;
  }
  // The unit is case-insensitive, and space around parts is allowed (httplib's own parse refused both).
  EXPECT_EQ(body_of(range("Bytes=0-9")), file.substr(0, 10));
  EXPECT_EQ(body_of(range("bytes= 0-4 , 8-9")).find(file.substr(8, 2)) != std::string::npos, true);
  // A JSON answer is never sliced by a Range header (it was: 200 with 11 bytes of JSON).
  {
    const std::string r = raw(d, "GET /jobs/" + id + " HTTP/1.1\r\nHost: x\r\nRange: bytes=0-10\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(status_of(r), 200);
    EXPECT_NO_THROW(json::parse(body_of(r))) << body_of(r);
  }
  // A well-formed range past the end is still 416.
  EXPECT_EQ(status_of(range("bytes=" + std::to_string(size + 5) + "-")), 416);
}

TEST(Hostile, ListingJobsDoesNotReparseTheirSpecs) {
  Daemon d({"--workers", "1", "--max-body-bytes", "2097152"});
  // derived is dropped on input; what remains is stored once and not sent back by /jobs.
  json spec = short_strip_spec();
  spec["derived"] = {{"junk", std::string(1000000, 'x')}};
  const std::string id = d.submit("strip2d", spec);
  auto r = d.get("/jobs");
  ASSERT_TRUE(r);
  EXPECT_LT(r->body.size(), 10000u);
  d.wait_final(id);
  auto store_size = std::filesystem::file_size(std::filesystem::path(d.data_dir()) / "jobs.sqlite");
  EXPECT_LT(store_size, 500000u) << "the derived block was stored";
}

TEST(Hostile, TooManyConnectionsFromOneClientDropTheOldestNotTheNewest) {
  Daemon d({"--workers", "1"});
  // Past the per-client cap (128 waiting), the oldest idle connection makes room: a new, quick
  // request from the same address is still answered.
  std::vector<int> fds;
  for (int i = 0; i < 200; ++i) {
    const int fd = connect_to(d.port());
    ASSERT_GE(fd, 0);
    send_all(fd, "GET / HTTP/1.1\r\n");
    fds.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const double t = now_s();
  auto r = d.get("/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_LT(now_s() - t, 0.1);
  // The first ones were told why and closed.
  const std::string first = read_until_close(fds[0], 2);
  EXPECT_EQ(status_of(first), 503) << first;
  for (int fd : fds) ::close(fd);
}

}  // namespace
}  // namespace colony::test

namespace colony::test {
namespace {

// A small tmpfs as the data dir (root only: skipped elsewhere), unmounted at the end.
class SmallDisk {
 public:
  explicit SmallDisk(const std::string& size) {
    dir_ = (std::filesystem::temp_directory_path() / ("colony_small_disk_" + std::to_string(::getpid()))).string();
    std::filesystem::create_directories(dir_);
    mounted_ = std::system(("mount -t tmpfs -o size=" + size + " tmpfs " + dir_ + " 2>/dev/null").c_str()) == 0;
  }
  ~SmallDisk() {
    if (mounted_) (void)!std::system(("umount " + dir_).c_str());
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  bool mounted() const { return mounted_; }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  bool mounted_ = false;
};

TEST(Hostile, DiskFullFailsTheJobKeepsServingAndLeavesNothingHalfWritten) {
  SmallDisk disk("3m");
  if (!disk.mounted()) GTEST_SKIP() << "needs root to mount a tmpfs";
  {
    Daemon d({"--workers", "1"}, disk.dir());
    // Snapshots of a growing colony fill 3 MiB long before 30,000 cells.
    const std::string id = d.submit("radial2d", {{"stop", {{"cells", 30000}}}, {"output", {{"snapshot_interval", 0.01}}}});
    const json s = d.wait_final(id, 120);
    EXPECT_EQ(s["status"], "failed");
    EXPECT_NE(s["message"].get<std::string>().find("disk full"), std::string::npos) << s.dump();
    // Nothing under a final name, no temporary file left holding the space.
    for (const auto& f : std::filesystem::directory_iterator(std::filesystem::path(disk.dir()) / "jobs" / id))
      ADD_FAILURE() << "left behind: " << f.path();
    auto r = d.get("/jobs/" + id + "/results/result.h5");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404);
    // The daemon keeps serving: a small job runs to the end.
    json small = short_strip_spec();
    small["output"] = {{"snapshot_interval", 1.0}, {"nutrient_snapshots", false}};
    const std::string ok = d.submit("strip2d", small);
    EXPECT_EQ(d.wait_final(ok)["status"], "successful");
    // The store's disk full: a submission answers 507 and changes nothing.
    const auto before = d.get_json("/jobs")["jobs"].size();
    {
      std::ofstream ballast(disk.dir() + "/ballast");
      std::string mb(1 << 20, 'x');
      for (int i = 0; i < 8 && ballast.write(mb.data(), static_cast<std::streamsize>(mb.size())); ++i) {}
    }
    auto full = d.post_json("/processes/strip2d/execution", short_strip_spec().dump());
    ASSERT_TRUE(full);
    EXPECT_EQ(full->status, 507) << full->body;
    std::filesystem::remove(disk.dir() + "/ballast");
    EXPECT_EQ(d.get_json("/jobs")["jobs"].size(), before);
    EXPECT_TRUE(d.get("/health"));
    EXPECT_EQ(d.terminate(30), 0);  // SIGTERM after a disk-full failure: a clean exit
  }
}

TEST(Hostile, AJobThatKeepsKillingTheDaemonIsNotRequeuedForever) {
  std::string dir = (std::filesystem::temp_directory_path() / ("colony_requeue_" + std::to_string(::getpid()))).string();
  std::filesystem::create_directories(dir);
  std::string id;
  for (int round = 1; round <= 3; ++round) {
    Daemon d({"--workers", "1"}, dir);
    if (round == 1) id = d.submit("strip2d", long_strip_spec(5.0));
    d.wait_for(id, [](const json& s) { return s["status"] == "running"; }, 60);
    d.kill9();
  }
  Daemon d({"--workers", "1"}, dir);
  const json s = d.get_json("/jobs/" + id);
  EXPECT_EQ(s["status"], "failed") << s.dump();
  EXPECT_NE(s["message"].get<std::string>().find("3 times"), std::string::npos) << s.dump();
  d.terminate(30);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace colony::test
