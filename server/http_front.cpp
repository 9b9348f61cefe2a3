#include "server/http_front.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstring>
#include <unordered_map>
#include <vector>

#include <nlohmann/json.hpp>

namespace colony::server {

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t") - a + 1);
}

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() <= 18 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string peer_address(int fd) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if (::getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) return "?";
  char buf[INET6_ADDRSTRLEN] = "?";
  if (a.ss_family == AF_INET) ::inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(&a)->sin_addr, buf, sizeof buf);
  else if (a.ss_family == AF_INET6) ::inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(&a)->sin6_addr, buf, sizeof buf);
  return buf;
}

void ip_and_port(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  const int rc = peer ? ::getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len)
                      : ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  if (rc != 0) return;
  char buf[INET6_ADDRSTRLEN] = "";
  if (a.ss_family == AF_INET) {
    auto* in = reinterpret_cast<sockaddr_in*>(&a);
    ::inet_ntop(AF_INET, &in->sin_addr, buf, sizeof buf);
    port = ntohs(in->sin_port);
  } else if (a.ss_family == AF_INET6) {
    auto* in = reinterpret_cast<sockaddr_in6*>(&a);
    ::inet_ntop(AF_INET6, &in->sin6_addr, buf, sizeof buf);
    port = ntohs(in->sin6_port);
  }
  ip = buf;
}

// One whole request from memory; the response to the socket, each write waiting at most the
// write timeout for the client to take it.
class RequestStream : public httplib::Stream {
 public:
  RequestStream(int fd, std::string request, int write_timeout_s)
      : fd_(fd), data_(std::move(request)), write_timeout_ms_(write_timeout_s * 1000) {}
  // A client that reads too slowly ends the response: the time its writes spent waiting may not
  // exceed the write timeout plus what the bytes sent allow at kMinRate (64 KiB/s). A download
  // at any real rate, or an event stream whose reader keeps up, never waits that long; a reader
  // taking a few bytes every 29 s no longer holds a worker for ever.
  static constexpr double kMinRate = 64 * 1024;
  bool is_readable() const override { return pos_ < data_.size(); }
  bool is_writable() const override {
    pollfd p{fd_, POLLOUT, 0};
    return ::poll(&p, 1, write_timeout_ms_) > 0 && !(p.revents & (POLLERR | POLLHUP | POLLNVAL));
  }
  ssize_t read(char* ptr, std::size_t size) override {
    const std::size_t n = std::min(size, data_.size() - pos_);
    std::memcpy(ptr, data_.data() + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, std::size_t size) override {
    while (true) {
      const ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n >= 0) {
        sent_ += static_cast<double>(n);
        return n;
      }
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
      const double allowed = write_timeout_ms_ / 1000.0 + sent_ / kMinRate - waited_;
      if (allowed <= 0) return -1;
      pollfd p{fd_, POLLOUT, 0};
      const double t0 = now_seconds();
      const int ready = ::poll(&p, 1, static_cast<int>(std::min<double>(allowed, write_timeout_ms_ / 1000.0) * 1000) + 1);
      waited_ += now_seconds() - t0;
      if (ready <= 0 || (p.revents & (POLLERR | POLLHUP | POLLNVAL))) return -1;
    }
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { ip_and_port(fd_, true, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { ip_and_port(fd_, false, ip, port); }
  socket_t socket() const override { return fd_; }

 private:
  int fd_;
  std::string data_;
  std::size_t pos_ = 0;
  int write_timeout_ms_;
  double sent_ = 0, waited_ = 0;  // bytes sent, seconds spent waiting for the client to read
};

}  // namespace

bool valid_range_header(const std::string& value) {
  // RFC 9110 14.1.2: "bytes=" 1#( first-pos "-" [ last-pos ] / "-" suffix-length ).
  const std::string v = trim(value);
  if (v.size() < 7 || lower(v.substr(0, 6)) != "bytes=") return false;
  std::size_t start = 6;
  int count = 0;
  while (start <= v.size()) {
    const std::size_t comma = v.find(',', start);
    const std::string spec = trim(v.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    const std::size_t dash = spec.find('-');
    if (dash == std::string::npos || spec.find('-', dash + 1) != std::string::npos) return false;
    const std::string a = spec.substr(0, dash), b = spec.substr(dash + 1);
    if (a.empty() ? !all_digits(b) : !all_digits(a) || (!b.empty() && (!all_digits(b) || std::stoll(b) < std::stoll(a))))
      return false;
    if (++count > 16) return false;  // more parts than any client needs: a cheap way to make work
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return count > 0;
}

struct GuardedServer::Connection {
  int fd = -1;
  std::string peer;
  std::string buf;         // received, not yet handed on (may hold the start of the next request)
  bool in_request = false; // the current request's first byte has arrived
  std::size_t need = 0;    // once the head is parsed: bytes of head + body in buf
  std::string head;        // the checked head handed to httplib
  double deadline = 0;     // when the current phase (idle, head, body) ends
  double waiting_since = 0;
  int served = 0;
  ~Connection() {
    if (fd >= 0) {
      ::shutdown(fd, SHUT_RDWR);
      ::close(fd);
    }
  }
};

namespace {

using Conn = GuardedServer::Connection;

// One send that never waits: the event loop must not stall on a client that does not read.
// The front's answers are small; a client whose socket buffer is full gets no answer.
void send_all_best_effort(int fd, const std::string& s) {
  (void)!::send(fd, s.data(), s.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
}

// Reads away what the client already sent (at most 256 KiB, never waiting): a socket closed
// with unread input answers with a reset, which can destroy the response still in flight.
void discard_input(int fd) {
  char buf[16384];
  for (int i = 0; i < 16 && ::recv(fd, buf, sizeof buf, MSG_DONTWAIT) > 0; ++i) {}
}

// A problem response written by the front itself; the connection is closed after it.
void reject(int fd, int status, const char* reason, const std::string& detail) {
  discard_input(fd);
  const nlohmann::json body = {{"type", "urn:colony:problem:http-" + std::to_string(status)},
                               {"title", reason}, {"status", status}, {"detail", detail}};
  const std::string b = body.dump();
  send_all_best_effort(fd, "HTTP/1.1 " + std::to_string(status) + " " + reason +
                               "\r\nContent-Type: application/problem+json\r\nContent-Length: " + std::to_string(b.size()) +
                               "\r\nConnection: close\r\n\r\n" + b);
}

// Has the client begun a request (bytes read, or waiting in the socket)? An idle keep-alive
// connection is closed without an answer; one mid-request is told why.
bool has_sent(const Conn& c) {
  char ch;
  return c.in_request || !c.buf.empty() || ::recv(c.fd, &ch, 1, MSG_PEEK | MSG_DONTWAIT) > 0;
}

// What to do with a connection whose buffer may hold a whole head.
enum class HeadVerdict { Incomplete, Ready, Rejected };

HeadVerdict check_head(Conn& c, const FrontOptions& opt) {
  std::size_t end = c.buf.find("\r\n\r\n");
  std::size_t sep = 4;
  if (const std::size_t lf = c.buf.find("\n\n"); lf != std::string::npos && (end == std::string::npos || lf < end)) {
    end = lf;
    sep = 2;
  }
  if (end == std::string::npos) {
    if (c.buf.size() > opt.max_head_bytes) {
      reject(c.fd, 431, "Request Header Fields Too Large", "the request head is larger than " + std::to_string(opt.max_head_bytes) + " bytes");
      return HeadVerdict::Rejected;
    }
    return HeadVerdict::Incomplete;
  }
  if (end + sep > opt.max_head_bytes) {
    reject(c.fd, 431, "Request Header Fields Too Large", "the request head is larger than " + std::to_string(opt.max_head_bytes) + " bytes");
    return HeadVerdict::Rejected;
  }
  // Lines of the head, CRLF or LF.
  std::vector<std::string> lines;
  for (std::size_t p = 0; p < end;) {
    std::size_t nl = c.buf.find('\n', p);
    if (nl == std::string::npos || nl > end) nl = end;
    std::string line = c.buf.substr(p, nl - p);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
    p = nl + 1;
  }
  std::string head = lines.empty() ? "" : lines[0] + "\r\n";
  int content_lengths = 0;
  std::size_t body = 0;
  bool expect_continue = false;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    const std::size_t colon = line.find(':');
    if (line.empty() || line[0] == ' ' || line[0] == '\t' || colon == std::string::npos || colon == 0) {
      reject(c.fd, 400, "Bad Request", "malformed header line " + std::to_string(i));
      return HeadVerdict::Rejected;
    }
    const std::string name = lower(line.substr(0, colon));
    const std::string value = trim(line.substr(colon + 1));
    if (name.find_first_of(" \t") != std::string::npos) {
      reject(c.fd, 400, "Bad Request", "whitespace in a header name");
      return HeadVerdict::Rejected;
    }
    if (name == "content-length") {
      if (++content_lengths > 1) {
        reject(c.fd, 400, "Bad Request", "more than one Content-Length header");
        return HeadVerdict::Rejected;
      }
      if (!all_digits(value)) {
        reject(c.fd, 400, "Bad Request", "Content-Length must be a decimal number of bytes");
        return HeadVerdict::Rejected;
      }
      body = static_cast<std::size_t>(std::stoull(value));
      if (body > opt.max_body_bytes) {
        reject(c.fd, 413, "Payload Too Large",
               "the request body is larger than the server's limit of " + std::to_string(opt.max_body_bytes) + " bytes (--max-body-bytes)");
        return HeadVerdict::Rejected;
      }
    } else if (name == "transfer-encoding") {
      reject(c.fd, 411, "Length Required",
             "request bodies must have a Content-Length (Transfer-Encoding is not accepted); at most " +
                 std::to_string(opt.max_body_bytes) + " bytes");
      return HeadVerdict::Rejected;
    } else if (name == "range") {
      if (!valid_range_header(value)) continue;  // not a bytes range set: ignored, the whole file is served
      // Written in the one form httplib's own parser takes (lower-case unit, no spaces).
      std::string canon = "Range: bytes=";
      for (char ch : value.substr(value.find('=') + 1))
        if (ch != ' ' && ch != '\t') canon += ch;
      head += canon + "\r\n";
      continue;
    } else if (name == "expect") {
      if (lower(value) != "100-continue") {
        reject(c.fd, 417, "Expectation Failed", "only Expect: 100-continue is understood");
        return HeadVerdict::Rejected;
      }
      expect_continue = true;
      continue;  // answered here, below
    }
    head += line + "\r\n";
  }
  head += "\r\n";
  c.head = std::move(head);
  c.buf.erase(0, end + sep);
  c.need = body;
  if (expect_continue && c.buf.size() < body) send_all_best_effort(c.fd, "HTTP/1.1 100 Continue\r\n\r\n");
  return HeadVerdict::Ready;
}

}  // namespace

GuardedServer::GuardedServer(FrontOptions opt) : opt_(std::move(opt)) {
  epoll_ = ::epoll_create1(EPOLL_CLOEXEC);
  wake_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (epoll_ < 0 || wake_ < 0) throw std::runtime_error("http front: cannot create epoll/eventfd");
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.ptr = nullptr;  // the wake-up descriptor
  ::epoll_ctl(epoll_, EPOLL_CTL_ADD, wake_, &ev);
  workers_ = std::make_unique<httplib::ThreadPool>(static_cast<std::size_t>(opt_.workers));
  // What httplib's Keep-Alive header advertises is what the front does.
  set_keep_alive_timeout(static_cast<time_t>(opt_.keep_alive_seconds));
  set_keep_alive_max_count(static_cast<std::size_t>(opt_.keep_alive_max_count));
  // The hand-over from httplib's accept loop is instantaneous: a small pool suffices.
  new_task_queue = [] { return new httplib::ThreadPool(2); };
  loop_thread_ = std::thread([this] { loop(); });
}

GuardedServer::~GuardedServer() {
  shutdown_front();
  if (epoll_ >= 0) ::close(epoll_);
  if (wake_ >= 0) ::close(wake_);
}

void GuardedServer::shutdown_front() {
  if (stopping_.exchange(true)) return;
  const std::uint64_t one = 1;
  (void)!::write(wake_, &one, sizeof one);
  if (loop_thread_.joinable()) loop_thread_.join();
  workers_->shutdown();
  std::lock_guard lock(mu_);
  incoming_.clear();
}

bool GuardedServer::process_and_close_socket(socket_t sock) {
  auto c = std::make_unique<Connection>();
  c->fd = sock;
  c->peer = peer_address(sock);
  ::fcntl(sock, F_SETFL, ::fcntl(sock, F_GETFL) | O_NONBLOCK);
  c->deadline = now_seconds() + opt_.header_seconds;  // a new connection owes its first request
  adopt(std::move(c));
  return true;
}

void GuardedServer::adopt(std::unique_ptr<Connection> c) {
  {
    std::lock_guard lock(mu_);
    if (stopping_) return;  // closed by the destructor of c
    incoming_.push_back(std::move(c));
  }
  const std::uint64_t one = 1;
  (void)!::write(wake_, &one, sizeof one);
}

void GuardedServer::loop() {
  std::unordered_map<Connection*, std::unique_ptr<Connection>> conns;
  std::unordered_map<std::string, int> per_client;
  auto drop = [&](Connection* c) {
    ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c->fd, nullptr);
    if (--per_client[c->peer] <= 0) per_client.erase(c->peer);
    conns.erase(c);
    waiting_ = static_cast<int>(conns.size());
  };
  // The longest-waiting connection (of one client, or of all when peer is empty): dropped first.
  auto oldest = [&](const std::string& peer) -> Connection* {
    Connection* o = nullptr;
    for (auto& [p, c] : conns)
      if ((peer.empty() || c->peer == peer) && (!o || c->waiting_since < o->waiting_since)) o = p;
    return o;
  };
  // A whole request in the buffer: off to a worker. Returns true when handed on.
  auto try_dispatch = [&](Connection* c) -> bool {
    if (c->head.empty()) {
      const HeadVerdict v = check_head(*c, opt_);
      if (v == HeadVerdict::Rejected) { drop(c); return true; }
      if (v == HeadVerdict::Incomplete) return false;
      c->deadline = now_seconds() + opt_.body_seconds;
    }
    if (c->buf.size() < c->need) return false;
    ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c->fd, nullptr);
    if (--per_client[c->peer] <= 0) per_client.erase(c->peer);
    std::unique_ptr<Connection> owned = std::move(conns[c]);
    conns.erase(c);
    waiting_ = static_cast<int>(conns.size());
    auto* raw = owned.release();
    workers_->enqueue([this, raw] { serve(std::unique_ptr<Connection>(raw)); });
    return true;
  };
  auto on_bytes = [&](Connection* c) {
    if (!c->in_request && !c->buf.empty()) {
      c->in_request = true;
      c->deadline = now_seconds() + opt_.header_seconds;
    }
    if (c->in_request) try_dispatch(c);
  };

  std::vector<epoll_event> events(256);
  while (!stopping_) {
    const int n = ::epoll_wait(epoll_, events.data(), static_cast<int>(events.size()), 100);
    for (int i = 0; i < n; ++i) {
      auto* c = static_cast<Connection*>(events[i].data.ptr);
      if (!c) {  // new or returning connections
        std::uint64_t v;
        (void)!::read(wake_, &v, sizeof v);
        std::deque<std::unique_ptr<Connection>> fresh;
        {
          std::lock_guard lock(mu_);
          fresh.swap(incoming_);
        }
        for (auto& f : fresh) {
          Connection* p = f.get();
          // Caps: the oldest waiting connection of this client, or of all, makes room.
          if (per_client[p->peer] >= opt_.max_waiting_per_client) {
            if (Connection* o = oldest(p->peer)) {
              if (has_sent(*o)) reject(o->fd, 503, "Service Unavailable", "too many connections from this client");
              drop(o);
            }
          }
          if (static_cast<int>(conns.size()) >= opt_.max_waiting) {
            if (Connection* o = oldest("")) {
              if (has_sent(*o)) reject(o->fd, 503, "Service Unavailable", "too many connections");
              drop(o);
            }
          }
          p->waiting_since = now_seconds();
          epoll_event ev{};
          ev.events = EPOLLIN | EPOLLRDHUP;
          ev.data.ptr = p;
          if (::epoll_ctl(epoll_, EPOLL_CTL_ADD, p->fd, &ev) != 0) continue;  // f closes it
          ++per_client[p->peer];
          conns[p] = std::move(f);
          waiting_ = static_cast<int>(conns.size());
          if (!p->buf.empty()) on_bytes(p);  // a pipelined request already here
        }
        continue;
      }
      if (!conns.count(c)) continue;
      bool closed = (events[i].events & (EPOLLERR | EPOLLHUP)) != 0;
      char buf[16384];
      while (!closed) {
        const ssize_t got = ::recv(c->fd, buf, sizeof buf, 0);
        if (got > 0) {
          c->buf.append(buf, static_cast<std::size_t>(got));
          if (c->buf.size() > opt_.max_head_bytes + opt_.max_body_bytes + sizeof buf) break;  // more than one request can be
          continue;
        }
        if (got == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) closed = true;
        break;
      }
      if (closed && c->buf.empty()) { drop(c); continue; }
      on_bytes(c);
      if (closed && conns.count(c)) drop(c);  // the rest of the request will never come
    }
    // Deadlines: a request whose head or body did not arrive in time; an idle keep-alive.
    const double t = now_seconds();
    std::vector<Connection*> late;
    for (auto& [p, c] : conns)
      if (t >= c->deadline) late.push_back(p);
    for (Connection* c : late) {
      if (c->in_request)
        reject(c->fd, 408, "Request Timeout", c->head.empty() ? "the request head did not arrive in time" : "the request body did not arrive in time");
      drop(c);
    }
  }
  conns.clear();
}

void GuardedServer::serve(std::unique_ptr<Connection> c) {
  while (true) {
    std::string request = std::move(c->head);
    request.append(c->buf, 0, c->need);
    c->buf.erase(0, c->need);
    c->head.clear();
    c->need = 0;
    c->in_request = false;
    ++c->served;
    RequestStream strm(c->fd, std::move(request), opt_.write_timeout_seconds);
    const bool close_connection = c->served >= opt_.keep_alive_max_count || stopping_;
    bool connection_closed = false;
    const bool ok = process_request(strm, close_connection, connection_closed, nullptr);
    if (!ok || close_connection || connection_closed || stopping_) return;  // c closes the socket
    // A keep-alive client usually sends its next request at once: wait for it here a moment
    // (kFollowUpMs), and serve it on this thread if it arrives whole, saving two hand-overs
    // through the event loop. Anything slower or partial goes back to the loop, which bounds it.
    constexpr int kFollowUpMs = 2;
    if (c->buf.empty()) {
      pollfd p{c->fd, POLLIN, 0};
      if (::poll(&p, 1, kFollowUpMs) > 0 && (p.revents & POLLIN)) {
        char buf[16384];
        const ssize_t got = ::recv(c->fd, buf, sizeof buf, MSG_DONTWAIT);
        if (got == 0) return;  // the client closed
        if (got > 0) c->buf.append(buf, static_cast<std::size_t>(got));
      }
    }
    if (!c->buf.empty()) {
      c->in_request = true;
      c->deadline = now_seconds() + opt_.header_seconds;
      const HeadVerdict v = check_head(*c, opt_);
      if (v == HeadVerdict::Rejected) return;
      if (v == HeadVerdict::Ready) {
        if (c->buf.size() >= c->need) continue;  // whole: serve it here
        c->deadline = now_seconds() + opt_.body_seconds;
      }
    } else {
      c->deadline = now_seconds() + opt_.keep_alive_seconds;
    }
    adopt(std::move(c));
    return;
  }
}

}  // namespace colony::server
