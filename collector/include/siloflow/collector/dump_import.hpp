#pragma once
// Reading LAMMPS / LIGGGHTS text dumps (`dump custom`) as pipeline snapshots, so
// runs made with other codes go through the same collector and analyzer.
//
// A dump frame is
//   ITEM: TIMESTEP / <step> / ITEM: NUMBER OF ATOMS / <n> /
//   ITEM: BOX BOUNDS ... / 3 lines / ITEM: ATOMS <column names> / n lines
// with the columns id x y z vx vy vz in any order (others, `type` among them, are
// ignored; radius or diameter, if present, gives per-grain sizes, and mass per-grain
// masses, which the flow rate then counts instead of the density's), SI units. Files
// may be gzip-compressed (`dump custom/gz`). Frames from a dump still being written:
// dump_follow.hpp. Coordinates are moved
// so that the aperture centre given by the caller is the origin (z = 0 the
// aperture plane, z up). A malformed line is reported with file and line.
//
// Crossings, which a dump does not record, are counted between consecutive
// frames by id: a grain above z = 0 in one frame counts as crossed downward when
// in the next it is below z = 0, has vanished (left the domain), or has jumped
// up by more than `reinsert_jump` (re-inserted at the top); a grain below z = 0
// that is above it in the next frame, without such a jump, counts -1. The
// first frame is therefore only the reference: `siloflow import-dump` streams
// the frames after it.
//
// Values no grain has are refused where they are read, "file:line: ..." (a dump of
// 1e300 radii used to make the run's crossed mass inf, which JSON cannot carry, and the
// collector then refused every run_end of the import, which sent it again for ever):
// positions within 1e5 m, velocities within 1e5 m/s, radius in (0, 1) m (diameter in
// (0, 2) m), mass in (0, 1e6) kg. After the shift to the aperture centre every snapshot
// is checked like the collector checks it (proto::check_snapshot), so an import never
// sends what the collector would drop.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "siloflow/proto/messages.hpp"

namespace siloflow::collector {

// The bounds of a dump's per-atom values (SI; exclusive).
inline constexpr double kDumpMaxPosition = 1e5;  // |x|, |y|, |z| [m]
inline constexpr double kDumpMaxSpeed = 1e5;     // |vx|, |vy|, |vz| [m/s]
inline constexpr double kDumpMaxRadius = 1;      // [m] (run_start.d < 1 m)
inline constexpr double kDumpMaxMass = 1e6;      // [kg]

struct DumpFrame {
  std::string where;  // "file:line" of its ITEM: TIMESTEP, for errors found after reading
  std::int64_t timestep = 0;
  std::vector<std::int64_t> id;
  std::vector<double> x, y, z, vx, vy, vz, radius;  // radius empty unless in the dump
  std::vector<double> mass;                         // [kg]; empty unless in the dump
};

// The longest line a dump may have (a reader of /dev/zero or of binary bytes finds no
// newline): beyond it, a line is refused as "not a dump's text" (kLineTooLong).
inline constexpr std::size_t kMaxDumpLine = std::size_t{1} << 20;
inline constexpr const char* kLineTooLong = "a line longer than 1 MiB: not a dump's text";

// Why `path` cannot be read as a dump file without --follow (a directory; a device, pipe
// or socket), or "" when it can or does not exist (its open then names it).
std::string not_a_dump_file(const std::string& path);

// The lines of a dump: line() gives the next whole line without its newline, false at
// the end of the input.
class LineSource {
 public:
  virtual ~LineSource() = default;
  virtual bool line(std::string& out) = 0;
};

// Thrown by a reader whose stop flag was set (SIGINT/SIGTERM) while it read.
struct DumpInterrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Reads frames one at a time from one dump.
class DumpReader {
 public:
  // A regular file, plain or gzip; throws if it cannot be opened, naming a directory, a
  // device or a pipe (which only --follow reads) as what it is.
  explicit DumpReader(std::string path);
  // Lines from elsewhere (a followed file or pipe, dump_follow.hpp); `path` names them in errors.
  DumpReader(std::string path, std::unique_ptr<LineSource> lines);
  ~DumpReader();
  bool next(DumpFrame& f);  // false at the end of the input; throws "file:line: ..." when malformed
  const std::string& path() const { return path_; }
  // Once `stop` is set, next() throws DumpInterrupted within 4096 lines.
  void stop_when(const std::atomic<bool>* stop) { stop_ = stop; }

 private:
  [[noreturn]] void fail(const std::string& what) const;
  bool line(std::string& out);
  std::string path_;
  std::unique_ptr<LineSource> lines_;
  std::int64_t line_no_ = 0;
  const std::atomic<bool>* stop_ = nullptr;
};

struct DumpImportOptions {
  int dim = 3;
  double d = 1e-3;             // [m]
  double aperture_radius = 0;  // R [m]
  double silo_radius = 0;      // H [m]
  double density = 2500;       // [kg/m^3]
  double gravity = 9.81;
  double dt = 0;                          // [s] per dump timestep; 0: the timestep number is the time
  std::array<double, 3> center{0, 0, 0};  // aperture centre in the dump's coordinates [m]
  std::int64_t open_step = 0;             // timestep at which the aperture opened
  double reinsert_jump = 0;               // [m]; 0 = 10 d
};

// Turns successive frames into snapshots: shifts, sorts by id, counts crossings.
class DumpConverter {
 public:
  // Throws std::invalid_argument naming the option (--dim, --d, --R, --H, --density,
  // --gravity, --dt, --center, --reinsert-jump) and its allowed range.
  explicit DumpConverter(DumpImportOptions o);
  // Throws "file:line: ..." for a frame whose timestep does not increase, a repeated id, or
  // a snapshot the collector would refuse (a time or crossed mass that is not finite, a
  // shifted position beyond proto's bounds).
  proto::Snapshot convert(DumpFrame f);
  proto::RunInfo run_info(const std::string& run_id, std::int64_t particles, double interval) const;
  std::int64_t crossed() const { return crossed_; }  // totals over the frames so far
  double crossed_mass() const { return crossed_mass_; }

 private:
  DumpImportOptions o_;
  std::unordered_map<std::int64_t, std::pair<double, double>> prev_z_;  // id -> (z, mass)
  std::int64_t last_step_ = 0;
  std::int64_t frames_ = 0;
  std::int64_t crossed_ = 0;
  double crossed_mass_ = 0;
};

}  // namespace siloflow::collector
