#pragma once
// Sending and receiving pipeline messages over ZeroMQ (cppzmq), and the rules
// for endpoints. One zmq::context_t per process, owned by main and handed in.
//
// Endpoint rule: ipc://, inproc:// and tcp:// on a loopback address
// (127.x.x.x, localhost, [::1]) stay on this machine. Binding anything else
// (tcp://*, tcp://0.0.0.0, an interface or a routable address) requires CURVE
// keys: the binding side (the server) has a key pair, connecting sides name the
// server's public key. docs/protocol.md says how to make and pass them.
#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>
#include <zmq.hpp>

#include "siloflow/proto/codec.hpp"

namespace siloflow::proto {

// Sends header + arrays as one multipart message. Returns false only when
// `dontwait` is set and the socket would block (a full queue).
bool send(zmq::socket_t& s, const MessageView& m, bool dontwait = false);
// Sends [routing id, header, arrays...] on a ROUTER socket.
bool send_to(zmq::socket_t& s, const zmq::message_t& routing_id, const MessageView& m);

// One received multipart message: the frames (kept alive here) and their
// decoding (views into the frames). With a routing id (ROUTER sockets) the
// first frame is that id, not part of the message.
struct Received {
  Received() = default;
  Received(const Received&) = delete;  // the decoding points into the frames (small ones are stored inline)
  Received& operator=(const Received&) = delete;
  std::optional<zmq::message_t> routing_id;
  std::vector<zmq::message_t> frames;
  Decoded decoded;
  bool ok() const { return decoded.ok; }
  const MessageView& message() const { return decoded.message; }
};
// Returns false if nothing arrived (dontwait); a malformed message returns true
// with decoded.ok == false and the error.
bool receive(zmq::socket_t& s, Received& out, bool routed, bool dontwait = true);

// zmq::poll that returns 0 (nothing ready) when a signal interrupts it, so the
// caller looks at its stop flag instead of failing with "Interrupted system call".
int poll(zmq::pollitem_t* items, std::size_t n, std::chrono::milliseconds timeout);

bool is_local_endpoint(std::string_view endpoint);

// A CURVE key pair in Z85 text (40 characters each).
struct CurveKeys {
  std::string public_key;
  std::string secret_key;
};
CurveKeys generate_curve_keys();
// Key files: lines "public = <z85>" and (secret files only) "secret = <z85>".
void write_curve_keys(const std::string& base_path, const CurveKeys& k);  // BASE.key (0600) and BASE.pub
// Writes a secret (a key, a token) to `path`: created private (0600) from the start, never
// readable by others, fsynced. Throws std::runtime_error "cannot write PATH (errno text)".
void write_secret_file(const std::string& path, const std::string& text);
// The run token kept in `path` (an import's or attach's --token-file), made and written
// there (0600) when the file does not exist, so that the same import continues its run
// in a recording a restarted collector resumed. Throws std::invalid_argument naming the
// file when it is open to other users (chmod 600) or holds no token (32-64 hex digits).
std::string token_from_file(const std::string& path);
CurveKeys read_curve_keys(const std::string& path);  // throws naming the file and what is missing
// A server public key given as a file path or as the 40-character Z85 text itself.
std::string resolve_public_key(const std::string& file_or_z85);

// `private://NAME`, the default endpoints (private://ingest, fields, requests): this
// user's ipc socket NAME in a directory only this user can enter, so no other local user
// can connect to send, read or stop anything: $XDG_RUNTIME_DIR/siloflow when
// XDG_RUNTIME_DIR is set (systemd's /run/user/UID), else /tmp/siloflow-UID. A binder makes
// the directory (0700); binder and connecter refuse it when it is not this user's or is
// open to others (another user could have made it first, to listen in), naming it and
// the fix. A tcp:// endpoint must name a port 0-65535 (or *): ZeroMQ would take 99999 as
// 34463. Any other endpoint is returned as it is.
std::string resolve_endpoint(const std::string& endpoint, bool binding);
inline constexpr std::string_view kPrivateScheme = "private://";

// Binds `s` to `endpoint` (resolve_endpoint first). A non-local endpoint is CURVE-secured with
// `server_keys`, and without them throws std::invalid_argument saying CURVE
// keys are needed and how to make them; local endpoints stay plain.
// Returns the endpoint as bound (a port given as * resolved).
std::string bind_endpoint(zmq::socket_t& s, const std::string& endpoint, const CurveKeys* server_keys,
                          std::string_view what);
// Connects `s`; with a server public key the connection is CURVE-encrypted,
// with the client's own key pair `client` if given (a server with an allow-list
// accepts only known clients), else an ephemeral one.
void connect_endpoint(zmq::socket_t& s, const std::string& endpoint, const std::string& server_public_key,
                      const CurveKeys* client = nullptr);

// The allowed client public keys: every "public = ..." line of the *.pub and
// *.key files in a directory, or of one file.
std::vector<std::string> read_allowed_clients(const std::string& dir_or_file);

// A ZAP handler (ZeroMQ's authentication protocol) that admits CURVE clients
// whose public key is in the allow-list. Bind it before the server sockets; the
// owner polls socket() and calls serve() when it is readable.
class CurveAllowList {
 public:
  CurveAllowList(zmq::context_t& ctx, std::vector<std::string> allowed_z85);
  zmq::socket_t& socket() { return sock_; }
  // Answers the waiting requests; returns how many clients were refused.
  int serve();

 private:
  zmq::socket_t sock_;
  std::vector<std::string> allowed_;
};

}  // namespace siloflow::proto
