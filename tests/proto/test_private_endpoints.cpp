// The default endpoints, private://NAME (proto/zmq_io.hpp): an ipc socket in a directory
// only this user can enter, made private by the binder, refused when open to others or not
// this user's; a collector bound there is reached by a client connecting to the same name.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "siloflow/proto/zmq_io.hpp"

namespace {

namespace fs = std::filesystem;
using siloflow::proto::resolve_endpoint;

struct RuntimeDir {  // XDG_RUNTIME_DIR pointed at a fresh directory for the test
  fs::path dir = fs::temp_directory_path() / ("siloflow-xdg-" + std::to_string(::getpid()));
  std::string old;
  RuntimeDir() {
    fs::create_directories(dir);
    if (const char* o = std::getenv("XDG_RUNTIME_DIR")) old = o;
    ::setenv("XDG_RUNTIME_DIR", dir.c_str(), 1);
  }
  ~RuntimeDir() {
    if (old.empty())
      ::unsetenv("XDG_RUNTIME_DIR");
    else
      ::setenv("XDG_RUNTIME_DIR", old.c_str(), 1);
    fs::remove_all(dir);
  }
};

TEST(PrivateEndpoints, BinderMakesAPrivateDirectoryAndClientsReachTheSameSocket) {
  RuntimeDir r;
  const fs::path d = r.dir / "siloflow";
  EXPECT_EQ(resolve_endpoint("tcp://127.0.0.1:5870", true), "tcp://127.0.0.1:5870");  // others as given
  EXPECT_EQ(resolve_endpoint("private://ingest", false), "ipc://" + d.string() + "/ingest");
  EXPECT_FALSE(fs::exists(d)) << "a client made the directory";
  zmq::context_t ctx;
  zmq::socket_t server(ctx, zmq::socket_type::rep), client(ctx, zmq::socket_type::req);
  siloflow::proto::bind_endpoint(server, "private://ingest", nullptr, "--listen");
  struct stat st {};
  ASSERT_EQ(::stat(d.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0700u) << "the socket's directory is open to others";
  EXPECT_EQ(st.st_uid, ::getuid());
  siloflow::proto::connect_endpoint(client, "private://ingest", "");
  client.send(zmq::str_buffer("hello"));
  zmq::message_t m;
  ASSERT_TRUE(server.recv(m));
  EXPECT_EQ(m.to_string(), "hello");
  // a second binder would take the socket over silently: refused while the first listens
  zmq::socket_t second(ctx, zmq::socket_type::rep);
  try {
    siloflow::proto::bind_endpoint(second, "private://ingest", nullptr, "--listen");
    ADD_FAILURE() << "a second collector took over a live socket";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is in use (another collector is bound there)"), std::string::npos)
        << e.what();
  }
  // once the first has gone, its stale socket file does not stand in the way
  server.close();  // (zmq's I/O thread closes the listener a moment later)
  bool bound = false;
  for (int i = 0; i < 100 && !bound; ++i) {
    try {
      siloflow::proto::bind_endpoint(second, "private://ingest", nullptr, "--listen");
      bound = true;
    } catch (const std::runtime_error&) { std::this_thread::sleep_for(std::chrono::milliseconds(20)); }
  }
  EXPECT_TRUE(bound) << "a stale socket file kept a new collector out";
}

TEST(PrivateEndpoints, ADirectoryOpenToOthersIsRefusedNamingIt) {
  RuntimeDir r;
  const fs::path d = r.dir / "siloflow";
  fs::create_directories(d);
  ::chmod(d.c_str(), 0777);  // as another user could have left it
  for (bool binding : {true, false}) {
    try {
      resolve_endpoint("private://ingest", binding);
      ADD_FAILURE() << "accepted a directory open to others";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(d.string() + " is not a directory of this user's"), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(resolve_endpoint("private://a/b", true), std::invalid_argument);
  EXPECT_THROW(resolve_endpoint("private://", true), std::invalid_argument);
}

}  // namespace
