// The study's HTTP server (study::HttpMonitor) against a hostile local user: symbolic
// links out of the study directory are not followed, and clients that open connections
// and send half a request do not block the page for others.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "siloflow/study/monitor.hpp"

namespace fs = std::filesystem;
using siloflow::study::HttpMonitor;

namespace {

struct Served {
  fs::path root, dir;
  std::unique_ptr<HttpMonitor> http;
  int port = 0;
  explicit Served(const std::string& name) {
    root = fs::path(::testing::TempDir()) / name;
    fs::remove_all(root);
    dir = root / "study";
    fs::create_directories(dir);
    std::ofstream(dir / "report.json") << R"({"runs": []})";
    std::ofstream(root / "secret.txt") << "TOPSECRET";
    http = std::make_unique<HttpMonitor>(dir, "127.0.0.1:0");
    const auto& u = http->url();  // http://127.0.0.1:PORT/
    port = std::stoi(u.substr(u.rfind(':') + 1));
  }
  ~Served() {
    http.reset();
    fs::remove_all(root);
  }
};

}  // namespace

TEST(HttpMonitor, ServesRegularFilesOnlyAndNoLinkOutOfTheStudy) {
  Served s("http_links");
  fs::create_symlink(s.root / "secret.txt", s.dir / "fields.json");
  fs::create_symlink(s.root / "secret.txt", s.dir / "evil.png");
  fs::create_symlink("/etc/passwd", s.dir / "passwd.png");
  fs::create_directory(s.dir / "dir.png");
  httplib::Client c("127.0.0.1", s.port);
  auto r = c.Get("/report.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body, R"({"runs": []})");
  EXPECT_TRUE(s.http->local());
  for (const char* path : {"/fields.json", "/plots/evil.png", "/plots/passwd.png", "/plots/dir.png",
                           "/plots/..%2Fsecret.png", "/plots/../secret.txt", "/../secret.txt"}) {
    r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_EQ(r->body.find("TOPSECRET"), std::string::npos) << path;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
  }
}

// A raw connection to the monitor on loopback (-1 when refused).
int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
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

// Five page requests in a row, each answered (200) within `seconds` (3 s at most).
void expect_answers_within(int port, double seconds, const std::string& why) {
  httplib::Client c("127.0.0.1", port);
  c.set_connection_timeout(3, 0);
  c.set_read_timeout(3, 0);
  for (int i = 0; i < 5; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = c.Get("/report.json");
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(r) << "request " << i << " not answered within 3 s " << why;
    EXPECT_EQ(r->status, 200);
    EXPECT_LT(dt, seconds) << "request " << i << " " << why;
  }
}

TEST(HttpMonitor, ClientsHoldingHalfSentRequestsDoNotBlockThePage) {
  Served s("http_slow");
  // more stalled connections than the library's default workers (8), each with half a header
  std::vector<int> stalled;
  for (int i = 0; i < 40; ++i) {
    const int fd = connect_to(s.port);
    ASSERT_GE(fd, 0);
    const std::string half = "GET /report.json HTTP/1.1\r\nHost: x\r\n";
    ASSERT_EQ(::send(fd, half.data(), half.size(), 0), static_cast<ssize_t>(half.size()));
    stalled.push_back(fd);
  }
  expect_answers_within(s.port, 2.0, "while 40 clients stall");
  // the stalled ones are dropped once they have sent nothing for the read timeout
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  int closed = 0;
  for (const int fd : stalled) {
    char b[64];
    timeval tv{0, 200000};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    const auto n = ::recv(fd, b, sizeof b, 0);  // 0 (closed) or a 4xx answer, then closed
    closed += n >= 0;
    ::close(fd);
  }
  EXPECT_EQ(closed, 40);
}

// Slow loris: more clients than there are workers, each trickling its request head a
// byte at a time, each byte well within any per-read timeout. None holds a worker while
// its head arrives, so the page still answers at once; each is closed when its head has
// not arrived within 2 s of its connection.
TEST(HttpMonitor, ClientsTricklingTheirHeadsByteByByteDoNotBlockThePage) {
  Served s("http_loris");
  const int clients = 300;  // more than kHttpWorkers (256)
  std::vector<int> slow;
  for (int i = 0; i < clients; ++i) {
    const int fd = connect_to(s.port);
    ASSERT_GE(fd, 0);
    slow.push_back(fd);
  }
  const std::string head = "GET /report.json HTTP/1.1\r\nHost: x\r\n";
  std::atomic<bool> trickling{true};
  std::thread loris([&] {  // one byte per client every 0.2 s
    for (std::size_t at = 0; trickling && at < head.size(); ++at) {
      for (const int fd : slow) ::send(fd, head.data() + at, 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  expect_answers_within(s.port, 1.0, "while " + std::to_string(clients) + " clients trickle");
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));  // past their 2 s
  trickling = false;
  loris.join();
  int closed = 0;
  for (const int fd : slow) {
    char b[64];
    timeval tv{0, 200000};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    closed += ::recv(fd, b, sizeof b, 0) == 0;  // closed, unanswered
    ::close(fd);
  }
  EXPECT_EQ(closed, clients) << "a head not complete 2 s after its connection is dropped";
}

// A second monitor cannot take a port a live one listens on (httplib's default
// SO_REUSEPORT let it, and the kernel then split the requests between the two studies).
TEST(HttpMonitor, ASecondMonitorCannotBindALiveOnesPort) {
  Served s("http_twice");
  try {
    HttpMonitor second(s.dir, "127.0.0.1:" + std::to_string(s.port));
    ADD_FAILURE() << "a second monitor bound port " << s.port;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot listen there"), std::string::npos) << e.what();
  }
  httplib::Client c("127.0.0.1", s.port);
  const auto r = c.Get("/report.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}
