#pragma once
// The live page's HTTP server: httplib's routing and answers behind an accept loop of
// our own, so that slow clients cannot hold the page.
//
// One thread polls the listening socket and every connection still sending its request
// head. A head must be complete (up to its blank line) within kHeadDeadline of the
// connection's accept and within kMaxHead bytes, or the connection is closed; while it
// arrives, byte by byte or not at all, it holds no worker. A complete head goes to one of
// the workers, which answers through httplib (Server::process_request, on a stream that
// replays the head and then reads the socket) and closes the connection. httplib's own
// loop gave each connection a worker from its accept on: 256 clients trickling a byte
// every half second, each within the read timeout, blocked every page.
#include <httplib.h>

#include <atomic>
#include <chrono>
#include <string>

namespace siloflow::study {

class GuardedServer : public httplib::Server {
 public:
  static constexpr std::chrono::milliseconds kHeadDeadline{2000};
  static constexpr std::size_t kMaxHead = 16 * 1024;

  GuardedServer();
  ~GuardedServer();
  GuardedServer(const GuardedServer&) = delete;
  GuardedServer& operator=(const GuardedServer&) = delete;

  // Listens on HOST:PORT (PORT 0: a free port; SO_REUSEADDR only, so a second server
  // cannot share a live one's port). Returns the port, or -1.
  int listen_on(const std::string& host, int port);
  // Accepts and answers until stop(), with `workers` answering at once. Its own thread.
  void serve(int workers);
  void stop();

 private:
  void answer(int fd, std::string head);
  int listener_ = -1;
  int wake_[2] = {-1, -1};  // stop() writes a byte: the poll loop ends
  std::atomic<bool> stopping_{false};
};

}  // namespace siloflow::study
