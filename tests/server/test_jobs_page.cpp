// The jobs page in headless Chromium (Debian's `chromium`), driven over the DevTools protocol
// (--remote-debugging-pipe: JSON messages on fds 3 and 4, each ended by a NUL byte). The test
// watches the live page: it lists a submitted job, shows it running with a cancel button and a
// growing chart, then shows it finish with a link to the result.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "daemon.hpp"

namespace colony::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* kChromium = "/usr/bin/chromium";

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class Browser {
 public:
  Browser() {
    char t[] = "/tmp/colony-chromium-XXXXXX";
    profile_ = mkdtemp(t);
    int to_browser[2], from_browser[2];
    if (pipe(to_browser) != 0 || pipe(from_browser) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      // fd 3: commands in, fd 4: answers out.
      dup2(to_browser[0], 3);
      dup2(from_browser[1], 4);
      const int devnull = ::open("/dev/null", O_WRONLY);
      dup2(devnull, 1);
      dup2(devnull, 2);
      for (int fd = 5; fd < 1024; ++fd) ::close(fd);
      const std::string dir = "--user-data-dir=" + profile_;
      execl(kChromium, kChromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-quic",
            "--remote-debugging-pipe", dir.c_str(), "about:blank", static_cast<char*>(nullptr));
      _exit(127);
    }
    ::close(to_browser[0]);
    ::close(from_browser[1]);
    out_ = to_browser[1];
    in_ = from_browser[0];
  }
  ~Browser() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (out_ >= 0) ::close(out_);
    if (in_ >= 0) ::close(in_);
    std::error_code ec;
    fs::remove_all(profile_, ec);
  }

  // Sends a command and waits for its answer (events in between are skipped).
  json call(const std::string& method, const json& params, const std::string& session = "", double timeout_s = 30) {
    const int id = ++next_id_;
    json msg = {{"id", id}, {"method", method}, {"params", params}};
    if (!session.empty()) msg["sessionId"] = session;
    std::string s = msg.dump();
    s.push_back('\0');
    if (::write(out_, s.data(), s.size()) != static_cast<ssize_t>(s.size())) return {{"error", "write failed"}};
    const double until = now_s() + timeout_s;
    while (now_s() < until) {
      const std::size_t z = buf_.find('\0');
      if (z != std::string::npos) {
        json m = json::parse(buf_.substr(0, z), nullptr, false);
        buf_.erase(0, z + 1);
        if (m.is_object() && m.value("id", -1) == id) return m;
        continue;
      }
      pollfd p{in_, POLLIN, 0};
      if (::poll(&p, 1, 200) <= 0) continue;
      char tmp[65536];
      const ssize_t n = ::read(in_, tmp, sizeof tmp);
      if (n <= 0) return {{"error", "browser closed the pipe"}};
      buf_.append(tmp, static_cast<std::size_t>(n));
    }
    return {{"error", "timeout waiting for " + method}};
  }

  // Opens `url` in a new tab; returns the session to talk to it.
  std::string open(const std::string& url) {
    const json t = call("Target.createTarget", {{"url", url}});
    const std::string target = t["result"].value("targetId", "");
    const json a = call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}});
    return a["result"].value("sessionId", "");
  }

  // Evaluates a JS expression in the page; its JSON-able value.
  json eval(const std::string& session, const std::string& expr) {
    const json r = call("Runtime.evaluate", {{"expression", expr}, {"returnByValue", true}}, session);
    if (!r.contains("result") || !r["result"].contains("result")) return nullptr;
    return r["result"]["result"].value("value", json());
  }

 private:
  std::string profile_, buf_;
  pid_t pid_ = -1;
  int out_ = -1, in_ = -1, next_id_ = 0;
};

// The state of a job's row as the page shows it, or null when it is not listed.
std::string row_state_js(const std::string& id) {
  return "(() => { const r = document.querySelector('tr[data-job=\"" + id + "\"]'); if (!r) return null;"
         " const a = r.querySelector('a.result-link');"
         " return {status: r.dataset.status, samples: Number(r.dataset.samples || 0),"
         " progress: Number(r.querySelector('progress').value), cancel: !!r.querySelector('button.cancel'),"
         " result: a ? a.getAttribute('href') : null, cells: r.querySelector('td.cells').textContent}; })()";
}

TEST(JobsPage, ListsASubmittedJobAndShowsItFinish) {
  if (access(kChromium, X_OK) != 0) GTEST_SKIP() << kChromium << " is not installed (scripts/test installs it)";
  Daemon d({"--workers", "1", "--heartbeat-seconds", "0.5"});
  Browser b;
  const std::string session = b.open("http://127.0.0.1:" + std::to_string(d.port()) + "/");
  ASSERT_FALSE(session.empty()) << "could not open the page in chromium";
  const std::string id = d.submit("strip2d", long_strip_spec(0.6));

  bool listed = false, saw_running = false;
  int max_samples_running = 0;
  json last;
  const double until = now_s() + 180;
  while (now_s() < until) {
    last = b.eval(session, row_state_js(id));
    if (last.is_object()) {
      listed = true;
      if (last["status"] == "running") {
        saw_running = true;
        EXPECT_TRUE(last["cancel"].get<bool>()) << "no cancel button on a running job";
        max_samples_running = std::max(max_samples_running, last["samples"].get<int>());
      }
      if (last["status"] == "successful") break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(listed) << "the page never listed job " << id;
  EXPECT_TRUE(saw_running) << "the page never showed the job running";
  EXPECT_GT(max_samples_running, 0) << "no live metrics reached the chart while the job ran";
  ASSERT_EQ(last["status"], "successful") << last.dump();
  EXPECT_EQ(last["progress"], 100);
  EXPECT_FALSE(last["cancel"].get<bool>());
  EXPECT_EQ(last["result"], "http://127.0.0.1:" + std::to_string(d.port()) + "/jobs/" + id + "/results/result.h5");
  // The chart holds every metrics sample the job produced.
  long samples = 0;
  for (const auto& e : read_events(d, "/jobs/" + id + "/events", 30)) samples += e.type == "metrics";
  const double settle = now_s() + 10;
  while (now_s() < settle && last["samples"].get<long>() != samples) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    last = b.eval(session, row_state_js(id));
  }
  EXPECT_EQ(last["samples"].get<long>(), samples);
  EXPECT_GT(samples, 10);
  EXPECT_EQ(last["cells"], std::to_string(d.get_json("/jobs/" + id)["metrics"]["cells"].get<long>()));

  // The cancel button works: a long job, cancelled from the page.
  const std::string longer = d.submit("strip2d", long_strip_spec(5.0));
  d.wait_for(longer, [](const json& s) { return s["status"] == "running"; });
  const double click_until = now_s() + 30;
  bool clicked = false;
  while (now_s() < click_until && !clicked) {
    clicked = b.eval(session, "(() => { const b = document.querySelector('tr[data-job=\"" + longer +
                                  "\"] button.cancel'); if (!b) return false; b.click(); return true; })()") == true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(clicked);
  EXPECT_EQ(d.wait_final(longer, 60)["status"], "dismissed");
}

// A sweep is one row (its runs are not rows of their own); the row expands to a chart of the
// chosen observable against the axis, one point per axis value, and a table of every run.
TEST(JobsPage, ShowsASweepAsOneRowThatExpandsToItsChartAndRuns) {
  if (access(kChromium, X_OK) != 0) GTEST_SKIP() << kChromium << " is not installed (scripts/test installs it)";
  Daemon d({"--workers", "2"});
  const json sweep = {{"base", {{"scene", "agents1d"}, {"params", {{"beta", 0.7}}}, {"numerics", {{"domain_length", 300}}},
                                {"stop", {{"time", 0.3}}}, {"output", {{"metrics_interval", 0.01}, {"snapshot_interval", 0.1}}}}},
                      {"axes", json::array({{{"field", "params.E"}, {"values", {1e6, 4e6, 1.6e7}}}})},
                      {"seeds", 2}};
  const auto r = d.post_json("/processes/sweep/execution", sweep.dump());
  ASSERT_TRUE(r && r->status == 201) << (r ? r->body : std::string("no answer"));
  const std::string id = json::parse(r->body)["jobID"];
  EXPECT_EQ(d.wait_final(id, 120)["status"], "successful");
  Browser b;
  const std::string session = b.open("http://127.0.0.1:" + std::to_string(d.port()) + "/");
  ASSERT_FALSE(session.empty());
  const std::string state =
      "(() => { const rows = document.querySelectorAll('#jobs > tbody > tr[data-job]');"
      " const r = document.querySelector('tr[data-job=\"" + id + "\"]'); if (!r) return {rows: rows.length};"
      " const t = r.querySelector('button.toggle'); const d = r.nextElementSibling;"
      " const open = d && d.classList.contains('sweep-detail') && !d.hidden;"
      " const cv = open ? d.querySelector('canvas.sweep-chart') : null;"
      " return {rows: rows.length, toggle: t ? t.textContent : '', status: r.dataset.status, open: !!open,"
      " points: cv ? Number(cv.dataset.points || 0) : 0, runs: open ? d.querySelectorAll('table.runs tbody tr').length : 0,"
      " ok: open ? d.querySelectorAll('table.runs td.status-successful').length : 0}; })()";
  json last;
  double until = now_s() + 30;
  while (now_s() < until) {
    last = b.eval(session, state);
    if (last.is_object() && last.value("status", "") == "successful") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_EQ(last.value("status", ""), "successful") << last.dump();
  EXPECT_EQ(last["rows"], 1) << "a sweep's runs must not be rows of the jobs list: " << last.dump();
  EXPECT_NE(last["toggle"].get<std::string>().find("6 runs"), std::string::npos) << last.dump();
  EXPECT_FALSE(last["open"].get<bool>());
  b.eval(session, "document.querySelector('tr[data-job=\"" + id + "\"] button.toggle').click()");
  until = now_s() + 30;
  while (now_s() < until) {
    last = b.eval(session, state);
    if (last["points"] == 3 && last["runs"] == 6) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(last["open"].get<bool>()) << last.dump();
  EXPECT_EQ(last["points"], 3) << "one point per value of params.E: " << last.dump();
  EXPECT_EQ(last["runs"], 6) << last.dump();
  EXPECT_EQ(last["ok"], 6) << last.dump();
}

// What the job page shows: its status, the frame its picture has loaded, how many frames it
// knows, whether it has settled on a finished job, and the charts' sample counts.
const char* kJobPageState =
    "(() => { const img = document.getElementById('frame'); const figs = [...document.querySelectorAll('figure.obs')];"
    " return {status: document.body.dataset.status || '', loaded: img.dataset.loaded === undefined ? -1 : Number(img.dataset.loaded),"
    " width: Number(img.dataset.loadedWidth || 0), frames: Number(document.body.dataset.frames || 0), settled: document.body.dataset.settled === 'true',"
    " links: document.querySelectorAll('a.result-link').length,"
    " samples: Object.fromEntries(figs.map(f => [f.dataset.key, Number(f.dataset.samples || 0)]))}; })()";

TEST(JobPage, ShowsARunningJobsPictureChangingAndTheFinishedJobsLastFrame) {
  if (access(kChromium, X_OK) != 0) GTEST_SKIP() << kChromium << " is not installed (scripts/test installs it)";
  Daemon d({"--workers", "1"});
  json spec = long_strip_spec(1.2);
  spec["output"]["snapshot_interval"] = 0.05;
  const std::string id = d.submit("strip2d", spec);
  d.wait_for(id, [](const json& s) { return s["status"] == "running"; });
  Browser b;
  const std::string session = b.open("http://127.0.0.1:" + std::to_string(d.port()) + "/jobs/" + id + "?f=html");
  ASSERT_FALSE(session.empty()) << "could not open the job page in chromium";
  std::set<int> loaded_while_running;
  json last;
  const double until = now_s() + 240;
  while (now_s() < until) {
    last = b.eval(session, kJobPageState);
    if (last.is_object()) {
      if (last["status"] == "running" && last["loaded"].get<int>() >= 0) {
        loaded_while_running.insert(last["loaded"].get<int>());
        EXPECT_GT(last["width"].get<int>(), 0) << "a picture that did not decode";
      }
      if (last["settled"].get<bool>()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
  }
  ASSERT_TRUE(last.is_object() && last["settled"].get<bool>()) << "the page never settled on the finished job: " << last.dump();
  EXPECT_GE(loaded_while_running.size(), 2u) << "the picture did not change while the job ran";
  EXPECT_EQ(last["status"], "successful");
  // The finished job's last frame, as the server lists them.
  const json frames = d.get_json("/jobs/" + id + "/frames");
  const int n = static_cast<int>(frames["frames"].size());
  EXPECT_GT(n, 10);
  EXPECT_EQ(last["frames"], n);
  const double settle = now_s() + 20;
  while (now_s() < settle && last["loaded"] != n - 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    last = b.eval(session, kJobPageState);
  }
  EXPECT_EQ(last["loaded"], n - 1) << last.dump();
  EXPECT_GT(last["width"].get<int>(), 0);
  EXPECT_EQ(last["links"], 2) << "links to result.h5 and result.xmf";
  // Every observable's chart holds every sample the job stored.
  const long samples = d.get_json("/jobs/" + id + "/observables")["samples"].get<long>();
  EXPECT_GT(samples, 50);
  for (const char* key : {"front_position", "roughness", "speed", "cells", "max_overlap", "dt"})
    EXPECT_EQ(last["samples"][key], samples) << key;
}

}  // namespace
}  // namespace colony::test
