#include "guarded_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <memory>
#include <vector>

namespace siloflow::study {
namespace {

using clock_type = std::chrono::steady_clock;

bool wait_for(int fd, short events, int ms) {
  pollfd p{fd, events, 0};
  int r;
  do { r = ::poll(&p, 1, ms); } while (r < 0 && errno == EINTR);
  return r > 0;
}

void address_of(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  ip.clear();
  port = 0;
  if ((peer ? ::getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len)
            : ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len)) != 0)
    return;
  char host[NI_MAXHOST], serv[NI_MAXSERV];
  if (::getnameinfo(reinterpret_cast<sockaddr*>(&a), len, host, sizeof host, serv, sizeof serv,
                    NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(serv);
  }
}

// A connection whose head has arrived: the head first, then the socket (a body, if any),
// each read within 1 s, each write within 5 s (httplib's SocketStream, with the head
// replayed).
class ReplayStream : public httplib::Stream {
 public:
  ReplayStream(int fd, std::string head) : fd_(fd), head_(std::move(head)) {}
  bool is_readable() const override { return at_ < head_.size() || wait_for(fd_, POLLIN, 1000); }
  bool is_writable() const override { return wait_for(fd_, POLLOUT, 5000); }
  ssize_t read(char* ptr, size_t size) override {
    if (at_ < head_.size()) {
      const size_t n = std::min(size, head_.size() - at_);
      std::memcpy(ptr, head_.data() + at_, n);
      at_ += n;
      return static_cast<ssize_t>(n);
    }
    if (!wait_for(fd_, POLLIN, 1000)) return -1;
    ssize_t r;
    do { r = ::recv(fd_, ptr, size, 0); } while (r < 0 && errno == EINTR);
    return r;
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (!is_writable()) return -1;
    ssize_t r;
    do { r = ::send(fd_, ptr, size, MSG_NOSIGNAL); } while (r < 0 && errno == EINTR);
    return r;
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { address_of(fd_, true, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { address_of(fd_, false, ip, port); }
  socket_t socket() const override { return fd_; }

 private:
  int fd_;
  std::string head_;
  std::size_t at_ = 0;
};

struct Pending {
  int fd;
  std::string head;
  clock_type::time_point deadline;
};

}  // namespace

GuardedServer::GuardedServer() {
  if (::pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) wake_[0] = wake_[1] = -1;
}

GuardedServer::~GuardedServer() {
  if (listener_ >= 0) ::close(listener_);
  for (int fd : wake_)
    if (fd >= 0) ::close(fd);
}

int GuardedServer::listen_on(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string h =
      host.size() > 2 && host.front() == '[' && host.back() == ']' ? host.substr(1, host.size() - 2) : host;
  if (::getaddrinfo(h.empty() ? nullptr : h.c_str(), std::to_string(port).c_str(), &hints, &found) != 0) return -1;
  std::unique_ptr<addrinfo, decltype(&::freeaddrinfo)> guard(found, &::freeaddrinfo);
  for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
    if (fd < 0) continue;
    int yes = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, 128) == 0) {
      listener_ = fd;
      std::string ip;
      int bound = 0;
      address_of(fd, false, ip, bound);
      return bound;
    }
    ::close(fd);
  }
  return -1;
}

void GuardedServer::stop() {
  stopping_ = true;
  if (wake_[1] >= 0) {
    const char b = 1;
    [[maybe_unused]] const auto n = ::write(wake_[1], &b, 1);
  }
}

// Long (~70 lines) on purpose: one poll loop, its three sources (stop, new connections,
// heads arriving) and its one sweep of expired heads, read top to bottom.
void GuardedServer::serve(int workers) {
  httplib::ThreadPool pool(static_cast<std::size_t>(workers));
  std::deque<Pending> pending;  // in order of accept: the oldest first
  std::vector<pollfd> fds;
  while (!stopping_) {
    fds.assign({{wake_[0], POLLIN, 0}, {listener_, POLLIN, 0}});
    for (const Pending& c : pending) fds.push_back({c.fd, POLLIN, 0});
    const int r = ::poll(fds.data(), fds.size(), 100);
    if (r < 0 && errno != EINTR) break;
    if (stopping_ || (fds[0].revents & POLLIN)) break;
    const auto now = clock_type::now();
    // heads arriving (before the new connections: `pending` and fds[2..] match)
    std::vector<bool> done(pending.size(), false);
    for (std::size_t q = 0; q < pending.size(); ++q) {
      if (!(fds[q + 2].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Pending& c = pending[q];
      char buf[4096];
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
      if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
      if (n <= 0) {
        ::close(c.fd);
        done[q] = true;
        continue;
      }
      c.head.append(buf, static_cast<std::size_t>(n));
      if (c.head.find("\r\n\r\n") != std::string::npos) {
        const int fd = c.fd;
        ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
        pool.enqueue([this, fd, head = std::move(c.head)]() mutable {
          answer(fd, std::move(head));
          ::close(fd);
        });
        done[q] = true;
      } else if (c.head.size() > kMaxHead) {
        ::close(c.fd);
        done[q] = true;
      }
    }
    // heads that did not arrive in time
    for (std::size_t q = 0; q < pending.size(); ++q)
      if (!done[q] && pending[q].deadline <= now) {
        ::close(pending[q].fd);
        done[q] = true;
      }
    std::deque<Pending> kept;
    for (std::size_t q = 0; q < pending.size(); ++q)
      if (!done[q]) kept.push_back(std::move(pending[q]));
    pending.swap(kept);
    // new connections
    if (fds[1].revents & POLLIN) {
      for (;;) {
        const int fd = ::accept4(listener_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd >= 0) {
          pending.push_back({fd, {}, now + kHeadDeadline});
          continue;
        }
        if ((errno == EMFILE || errno == ENFILE) && !pending.empty()) {
          ::close(pending.front().fd);  // out of descriptors: the oldest waiting head goes
          pending.pop_front();
          continue;
        }
        break;
      }
    }
  }
  for (const Pending& c : pending) ::close(c.fd);
  pool.shutdown();
}

void GuardedServer::answer(int fd, std::string head) {
  ReplayStream strm(fd, std::move(head));
  bool closed = false;
  process_request(strm, /*close_connection=*/true, closed, [&](httplib::Request& req) {
    strm.get_remote_ip_and_port(req.remote_addr, req.remote_port);
    std::string ip;
    strm.get_local_ip_and_port(ip, req.local_port);
    req.local_addr = ip;
  });
}

}  // namespace siloflow::study
