#pragma once
// Typed messages of the pipeline on top of the generic frame format
// (message.hpp). Binary bodies are little-endian packed structs of fixed size;
// run_start, run_end, field_update and control carry a JSON object. Every
// field is SI (m, s, kg). docs/protocol.md lists each body byte by byte.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "siloflow/proto/codec.hpp"

namespace siloflow::proto {

// run_start: everything needed to interpret the run's snapshots.
struct RunInfo {
  std::string run_id;
  std::string source = "siloflow sim";  // or "import-dump", "replay"
  std::string code_version;
  int dim = 3;                      // 2 (quasi-2D, y = 0) or 3
  double d = 1e-3;                  // mean grain diameter [m]
  double aperture_radius = 0;       // R [m]
  double silo_radius = 0;           // H [m]
  double density = 2500;            // grain material density rho [kg/m^3]
  double gravity = 9.81;            // g [m/s^2]
  double dt = 0;                    // DEM time step [s] (0 if unknown)
  std::int64_t snapshot_every = 0;  // steps between snapshots
  double snapshot_interval = 0;     // simulated seconds between snapshots
  std::uint64_t seed = 0;
  std::int64_t particles = 0;  // grains at the start
  std::string config_toml;     // the full run configuration, for the record
  // The sim's secret for this run (32 hex digits, random, kept in its checkpoint): the
  // collector binds the run to the first run_start's token and refuses a run_start of the
  // same run with another (a second sim with the same run id, a forger). Never recorded
  // nor published: the collector strips it. Empty from senders that predate it.
  std::string token;
  // token_digest(token), set by the collector in the run_start it records (never sent by
  // a sim; a received one is ignored): a collector that resumes the recording lets only
  // the run's own sim (or import) continue the run, not the first client to announce it.
  // Empty in recordings made before it, and for runs announced without a token.
  std::string token_digest;
};

// A fresh run token: 128 random bits from the operating system (libsodium), as 32 hex digits.
std::string make_run_token();
// BLAKE2b-256 of `token`, as 64 hex digits: safe to record (a 128-bit random token cannot
// be recovered from it); "" for "".
std::string token_digest(const std::string& token);

// snapshot body (56 bytes).
struct SnapshotHeader {
  std::int64_t step = 0;
  double time = 0;                 // simulated time [s]
  double discharge_time = 0;       // time since the aperture opened [s]
  std::uint64_t count = 0;         // grains in the arrays
  std::int64_t crossed = 0;        // net grains through z = 0 downwards since the previous snapshot
  double crossed_mass = 0;         // their mass [kg]
  std::int64_t retained_from = 0;  // the lowest sequence number the sender can still send again (0: unknown)
};
// The arrays of a snapshot: id (i64), x y z vx vy vz (f64 or f32, the same for
// all six), optional radius; all of length `count`, in id order.
struct Snapshot {
  std::string run_id;
  std::uint64_t seq = 0;
  SnapshotHeader header;
  std::vector<std::int64_t> id;
  std::vector<double> x, y, z, vx, vy, vz;
  std::vector<double> radius;  // empty when not sent
};

// heartbeat body (24 bytes).
struct Heartbeat {
  std::int64_t step = 0;
  double time = 0;
  std::int64_t wall_unix_ns = 0;
};

// Why a run stopped: it ran its course, a signal (its sim continues it from its checkpoint),
// a control message, its stream was lost, an error. parse_run_end refuses any other.
inline constexpr std::array<std::string_view, 5> kRunEndReasons = {"completed", "interrupted", "stopped", "stream_lost",
                                                                   "failed"};
// run_end: why the run stopped, and its totals.
struct RunEnd {
  std::string reason = "completed";  // one of kRunEndReasons
  std::int64_t steps = 0;
  double time = 0;
  std::int64_t snapshots = 0;
  std::int64_t crossed = 0;
  double crossed_mass = 0;
  double discharge_time = 0;
};

// ack body (16 bytes): the collector recorded every message of the run up to
// and including `seq`; status 0 = ok, 1 = unknown run (send run_start again),
// 2 = a later message came first (one was lost on the way): send everything
// after `seq` again (go-back-N), 3 = refused: the run belongs to another sim (its
// run_start carried another token) or the message is not acceptable; stop streaming it.
struct Ack {
  std::uint64_t seq = 0;
  std::uint32_t status = 0;
  std::uint32_t reserved = 0;
};
inline constexpr std::uint32_t kAckOk = 0;
inline constexpr std::uint32_t kAckUnknownRun = 1;
inline constexpr std::uint32_t kAckResend = 2;
inline constexpr std::uint32_t kAckRefused = 3;

// A run id the collector accepts: 1 to 128 printable ASCII characters, no spaces.
bool valid_run_id(std::string_view id);

std::string run_info_json(const RunInfo& r);
// Throws std::invalid_argument naming the field for a wrong type or a value no run has:
// dim 2 or 3, 0 < d < 1 m, density > 0, aperture_radius and silo_radius in [0, 1e5 d],
// gravity, dt, snapshot_interval finite (dt, interval >= 0), snapshot_every >= 0,
// particles in [0, 1e10].
RunInfo parse_run_info(std::string_view json);
// A silo a run can have: aperture_radius < silo_radius; throws std::invalid_argument naming
// the field. The collector requires it of every run_start it records; parse_run_info does
// not (the RunInfo inside a field update or a test's message may leave the silo unset).
void check_run_geometry(const RunInfo& r);
std::string run_end_json(const RunEnd& r);
// Throws std::invalid_argument naming the field: steps and snapshots >= 0, |crossed| <= 1e15,
// time, crossed_mass and discharge_time finite.
RunEnd parse_run_end(std::string_view json);

// Body encoders / decoders for the binary kinds.
std::string snapshot_body(const SnapshotHeader& h);
std::string heartbeat_body(const Heartbeat& h);
std::string ack_body(const Ack& a);
// Throw std::invalid_argument when the body has the wrong size.
SnapshotHeader parse_snapshot_body(std::string_view body);
Heartbeat parse_heartbeat_body(std::string_view body);
Ack parse_ack_body(std::string_view body);

// The arrays of a snapshot as spans (the sim passes its own SoA arrays: no copy).
struct SnapshotArrays {
  std::span<const std::int64_t> id;
  std::span<const double> x, y, z, vx, vy, vz;
  std::span<const double> radius;  // empty: not sent
};
SnapshotArrays arrays_of(const Snapshot& s);

// The values of a snapshot within what a run can hold (to_snapshot and view_snapshot check
// them; a source may check what it is about to send): time, discharge_time, crossed_mass
// finite, |crossed| <= 1e10, positions within 1e6 m, speeds within 1e6 m/s (NaN and inf
// refused), radius (when sent) in (0, 1] m. Generous: grains below the aperture have
// z < 0, and a grain may be anywhere within a few silo sizes. One pass over the arrays.
// Throws std::invalid_argument naming the field and the grain's index.
void check_snapshot(const SnapshotHeader& h, const SnapshotArrays& a);

// A snapshot message over `a` (which must outlive it); `body` receives the body bytes.
MessageView snapshot_message(std::string run_id, const SnapshotHeader& h, const SnapshotArrays& a, std::string& body);
// The arrays of a snapshot message checked against its header: `id` (i64) and
// x y z vx vy vz (f64 or f32), optional `radius`, each `count` elements of width
// 1. The one place these rules live (to_snapshot, view_snapshot and the HDF5
// recorder use it); throws std::invalid_argument naming the array.
struct SnapshotLayout {
  SnapshotHeader header;
  const ArrayView* id = nullptr;
  std::array<const ArrayView*, 6> real{};  // x y z vx vy vz
  const ArrayView* radius = nullptr;       // nullptr when not sent
};
SnapshotLayout snapshot_layout(const MessageView& m);

// A decoded snapshot message into owned arrays (f32 widened to f64); throws
// std::invalid_argument naming the array that is missing or has a wrong length, or the
// field holding a value no run has (check_snapshot).
Snapshot to_snapshot(const MessageView& m);

// A decoded snapshot message without copying: the arrays are views into the
// received frames when they are f64 and aligned, else (f32, or unaligned
// frames) into converted copies held in `owned`. Validated like to_snapshot.
struct SnapshotRef {
  SnapshotHeader header;
  SnapshotArrays arrays;
  Snapshot owned;
  SnapshotRef() = default;
  SnapshotRef(const SnapshotRef&) = delete;  // a copy would point into the original's `owned`
  SnapshotRef& operator=(const SnapshotRef&) = delete;
  SnapshotRef(SnapshotRef&&) = default;  // moving keeps the vectors' buffers
  SnapshotRef& operator=(SnapshotRef&&) = default;
};
SnapshotRef view_snapshot(const MessageView& m);

// A message with a body and no arrays (run_start, heartbeat, run_end, ack, ...).
MessageView body_message(Kind k, std::string run_id, std::string_view body);

}  // namespace siloflow::proto
