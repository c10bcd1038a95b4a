#include "siloflow/proto/zmq_io.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "siloflow/proto/messages.hpp"

namespace siloflow::proto {

bool send(zmq::socket_t& s, const MessageView& m, bool dontwait) {
  const std::vector<std::byte> header = encode_header(m);
  const auto flags = dontwait ? zmq::send_flags::dontwait : zmq::send_flags::none;
  const auto more = flags | zmq::send_flags::sndmore;
  zmq::message_t h(header.data(), header.size());
  if (!s.send(h, m.arrays.empty() ? flags : more)) return false;
  // once the first part is queued the rest of the message always is (atomic delivery)
  for (std::size_t i = 0; i < m.arrays.size(); ++i) {
    zmq::message_t a(m.arrays[i].data, m.arrays[i].bytes());
    s.send(a, i + 1 == m.arrays.size() ? zmq::send_flags::none : zmq::send_flags::sndmore);
  }
  return true;
}

bool send_to(zmq::socket_t& s, const zmq::message_t& routing_id, const MessageView& m) {
  zmq::message_t id(routing_id.data(), routing_id.size());
  s.send(id, zmq::send_flags::sndmore);
  return send(s, m, false);
}

bool receive(zmq::socket_t& s, Received& out, bool routed, bool dontwait) {
  out.frames.clear();
  out.routing_id.reset();
  out.decoded = Decoded{};
  for (;;) {
    zmq::message_t part;
    const bool first = out.frames.empty() && !out.routing_id;
    zmq::recv_result_t r;
    for (;;) {
      try {
        r = s.recv(part, first && dontwait ? zmq::recv_flags::dontwait : zmq::recv_flags::none);
        break;
      } catch (const zmq::error_t& e) {
        if (e.num() != EINTR) throw;
        if (first) return false;  // interrupted before anything arrived
      }
    }
    if (!r) return false;  // nothing waiting
    const bool more = part.more();
    if (routed && !out.routing_id)
      out.routing_id = std::move(part);
    else
      out.frames.push_back(std::move(part));
    if (!more) break;
  }
  std::vector<Frame> views;
  views.reserve(out.frames.size());
  for (const auto& f : out.frames) views.emplace_back(static_cast<const std::byte*>(f.data()), f.size());
  out.decoded = decode(views);
  return true;
}

int poll(zmq::pollitem_t* items, std::size_t n, std::chrono::milliseconds timeout) {
  try {
    return zmq::poll(items, n, timeout);
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return 0;
    throw;
  }
}

bool is_local_endpoint(std::string_view e) {
  if (e.starts_with("ipc://") || e.starts_with("inproc://")) return true;
  if (!e.starts_with("tcp://")) return false;
  std::string_view host = e.substr(6);
  if (host.starts_with("[")) return host.starts_with("[::1]");
  host = host.substr(0, host.rfind(':'));
  return host == "localhost" || host.starts_with("127.");
}

CurveKeys generate_curve_keys() {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0)
    throw std::runtime_error("cannot make CURVE keys: this libzmq was built without CURVE support");
  return {pub, sec};
}

void write_secret_file(const std::string& path, const std::string& text) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  const bool ok = fd >= 0 && ::fchmod(fd, 0600) == 0 &&
                  ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && ::fsync(fd) == 0;
  const int err = errno;
  if (fd >= 0) ::close(fd);
  if (!ok) throw std::runtime_error("cannot write " + path + " (" + std::strerror(err) + ")");
}

std::string token_from_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno != ENOENT) throw std::invalid_argument("--token-file " + path + ": " + std::strerror(errno));
    const std::string t = make_run_token();
    write_secret_file(path, t + "\n");
    return t;
  }
  if (!S_ISREG(st.st_mode)) throw std::invalid_argument("--token-file " + path + ": not a regular file");
  if ((st.st_mode & 077) != 0)
    throw std::invalid_argument("--token-file " + path + ": readable by other users (chmod 600 " + path + ")");
  std::ifstream in(path);
  std::string t;
  in >> t;
  const bool hex = !t.empty() && t.find_first_not_of("0123456789abcdef") == std::string::npos;
  if (!hex || t.size() < 32 || t.size() > 64)
    throw std::invalid_argument("--token-file " + path +
                                ": holds no run token (32-64 hex digits); remove it to make a new one");
  return t;
}

void write_curve_keys(const std::string& base, const CurveKeys& k) {
  const std::string sec = base + ".key", pub = base + ".pub";
  write_secret_file(sec, "# siloflow CURVE key pair: keep this file secret\npublic = " + k.public_key +
                             "\nsecret = " + k.secret_key + "\n");
  std::ofstream out(pub);
  if (!out) throw std::runtime_error("cannot write " + pub);
  out << "# siloflow CURVE public key: give it to the clients\npublic = " << k.public_key << "\n";
}

CurveKeys read_curve_keys(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("CURVE key file " + path + ": cannot open it (make one with `siloflow keygen`)");
  CurveKeys k;
  std::string line;
  while (std::getline(in, line)) {
    const auto eq = line.find('=');
    if (line.empty() || line[0] == '#' || eq == std::string::npos) continue;
    std::string key = line.substr(0, eq), val = line.substr(eq + 1);
    auto trim = [](std::string& s) {
      s.erase(0, s.find_first_not_of(" \t"));
      s.erase(s.find_last_not_of(" \t\r") + 1);
    };
    trim(key);
    trim(val);
    if (val.size() != 40)
      throw std::invalid_argument("CURVE key file " + path + ": " + key + " is not 40 Z85 characters");
    if (key == "public")
      k.public_key = val;
    else if (key == "secret")
      k.secret_key = val;
  }
  if (k.public_key.empty()) throw std::invalid_argument("CURVE key file " + path + ": no 'public = ...' line");
  return k;
}

std::string resolve_public_key(const std::string& v) {
  if (v.empty()) return {};
  struct stat st {};
  if (::stat(v.c_str(), &st) == 0) return read_curve_keys(v).public_key;
  if (v.size() == 40) return v;
  throw std::invalid_argument("server key '" + v + "': neither a key file nor a 40-character Z85 key");
}

std::string resolve_endpoint(const std::string& endpoint, bool binding) {
  if (endpoint.find("://") == std::string::npos)  // `foo` was told it needs CURVE keys to bind beyond this machine
    throw std::invalid_argument("endpoint " + endpoint +
                                ": not an endpoint (give ipc://PATH, tcp://HOST:PORT or private://NAME)");
  if (endpoint.starts_with("tcp://")) {
    // ZeroMQ takes the port modulo 65536 (tcp://127.0.0.1:99999 bound 34463 without a word)
    const auto colon = endpoint.rfind(':');
    const std::string port = colon > 5 ? endpoint.substr(colon + 1) : "";
    const bool digits = !port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos;
    if (!(port == "*" || (digits && std::stoi(port) <= 65535)))
      throw std::invalid_argument("endpoint " + endpoint + ": give tcp://HOST:PORT with PORT 0-65535 (0 or *: any)");
    return endpoint;
  }
  if (!endpoint.starts_with(kPrivateScheme)) return endpoint;
  const std::string name = endpoint.substr(kPrivateScheme.size());
  if (name.empty() || name.find('/') != std::string::npos)
    throw std::invalid_argument("endpoint " + endpoint + ": give private://NAME, NAME without '/'");
  const char* xdg = std::getenv("XDG_RUNTIME_DIR");
  const std::string dir = xdg && *xdg && std::filesystem::is_directory(xdg)
                              ? std::string(xdg) + "/siloflow"
                              : "/tmp/siloflow-" + std::to_string(::getuid());
  if (binding && ::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST)
    throw std::runtime_error("endpoint " + endpoint + ": cannot make " + dir + " (" + std::strerror(errno) + ")");
  struct stat st {};
  if (::lstat(dir.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode) || st.st_uid != ::getuid() || (st.st_mode & 077) != 0)
      throw std::invalid_argument("endpoint " + endpoint + ": " + dir +
                                  " is not a directory of this user's that only it can enter (another user could "
                                  "listen in); remove it, or give an endpoint of your own (--listen / --to ipc://...)");
  }
  return "ipc://" + dir + "/" + name;
}

namespace {
// An ipc socket file that a live process listens on (zmq would take it over silently: the
// first binder would lose its clients without a word).
bool ipc_in_use(const std::string& path) {
  sockaddr_un a{};
  if (path.size() >= sizeof a.sun_path) return false;
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const bool live = ::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return live;
}
}  // namespace

std::string bind_endpoint(zmq::socket_t& s, const std::string& given, const CurveKeys* keys, std::string_view what) {
  const std::string endpoint = resolve_endpoint(given, true);
  if (endpoint.starts_with("ipc://") && ipc_in_use(endpoint.substr(6)))
    throw std::runtime_error(std::string(what) + " " + given + ": " + endpoint.substr(6) +
                             " is in use (another collector is bound there); stop it, or give another endpoint");
  const bool local = is_local_endpoint(endpoint);
  if (!local && keys && !keys->secret_key.empty()) {  // this machine's own endpoints need no keys
    s.set(zmq::sockopt::curve_server, 1);
    s.set(zmq::sockopt::curve_secretkey, keys->secret_key);
  } else if (!local) {
    throw std::invalid_argument(std::string(what) + " " + endpoint +
                                ": binding beyond this machine needs CURVE keys; make them with `siloflow keygen "
                                "--out NAME` and pass --curve-key NAME.key (docs/protocol.md)");
  }
  try {
    s.bind(endpoint);
  } catch (const zmq::error_t& e) {
    throw std::runtime_error(std::string(what) + " " + endpoint + ": cannot bind (" + e.what() + ")");
  }
  // a private socket is this user's alone whatever the umask (its directory is 0700 too)
  if (given.starts_with(kPrivateScheme) && ::chmod(endpoint.substr(6).c_str(), 0600) != 0)
    throw std::runtime_error(std::string(what) + " " + given + ": cannot make " + endpoint.substr(6) + " private (" +
                             std::strerror(errno) + ")");
  return s.get(zmq::sockopt::last_endpoint);
}

void connect_endpoint(zmq::socket_t& s, const std::string& given, const std::string& server_public_key,
                      const CurveKeys* client) {
  const std::string endpoint = resolve_endpoint(given, false);
  if (!server_public_key.empty()) {
    if (client && client->secret_key.empty())
      throw std::invalid_argument("client CURVE key: the file holds no secret key (use the .key file)");
    const CurveKeys mine = client ? *client : generate_curve_keys();
    s.set(zmq::sockopt::curve_serverkey, server_public_key);
    s.set(zmq::sockopt::curve_publickey, mine.public_key);
    s.set(zmq::sockopt::curve_secretkey, mine.secret_key);
  }
  try {
    s.connect(endpoint);
  } catch (const zmq::error_t& e) {
    throw std::invalid_argument("endpoint " + endpoint + ": cannot connect (" + e.what() + ")");
  }
}

}  // namespace siloflow::proto

namespace siloflow::proto {

std::vector<std::string> read_allowed_clients(const std::string& where) {
  namespace fs = std::filesystem;
  std::vector<std::string> keys;
  auto take = [&](const fs::path& f) { keys.push_back(read_curve_keys(f.string()).public_key); };
  if (fs::is_directory(where)) {
    for (const auto& e : fs::directory_iterator(where))
      if (e.path().extension() == ".pub") take(e.path());
  } else {
    take(where);
  }
  if (keys.empty()) throw std::invalid_argument("--curve-clients " + where + ": no client key (*.pub) found");
  return keys;
}

CurveAllowList::CurveAllowList(zmq::context_t& ctx, std::vector<std::string> allowed)
    : sock_(ctx, zmq::socket_type::rep), allowed_(std::move(allowed)) {
  sock_.set(zmq::sockopt::linger, 0);
  sock_.bind("inproc://zeromq.zap.01");
}

int CurveAllowList::serve() {
  int refused = 0;
  for (;;) {
    std::vector<zmq::message_t> req;
    zmq::message_t part;
    try {
      if (!sock_.recv(part, zmq::recv_flags::dontwait)) break;
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) break;
      throw;
    }
    req.push_back(std::move(part));
    while (req.back().more()) {
      zmq::message_t more;
      (void)sock_.recv(more, zmq::recv_flags::none);
      req.push_back(std::move(more));
    }
    // request: version, request id, domain, address, identity, mechanism, credentials...
    bool ok = false;
    if (req.size() >= 7 && req[5].to_string() == "CURVE" && req[6].size() == 32) {
      char z85[41];
      zmq_z85_encode(z85, static_cast<const std::uint8_t*>(req[6].data()), 32);
      ok = std::find(allowed_.begin(), allowed_.end(), std::string(z85)) != allowed_.end();
    }
    refused += !ok;
    const std::string request_id = req.size() > 1 ? req[1].to_string() : "";
    const std::string parts[] = {"1.0", request_id, ok ? "200" : "400", ok ? "OK" : "client key not allowed", "", ""};
    for (int i = 0; i < 6; ++i) {
      zmq::message_t m(parts[i].data(), parts[i].size());
      sock_.send(m, i < 5 ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
  }
  return refused;
}

}  // namespace siloflow::proto
