#pragma once
// The study supervisor behind `siloflow study`: a whole study (several aperture
// radii) through the real pipeline. It starts one collector, one analyzer and one
// sim per radius as separate processes of this binary (/proc/self/exe), runs as
// many sims at once as the machine has cores, restarts a collector or analyzer
// that dies, reports a sim that fails and goes on, and leaves in OUT:
//   study.toml      the resolved study (a resumed study reads it back)
//   recording.h5    every snapshot (the collector's)
//   report.json, fields.json, *.png, *.svg   the analyzer's
//   status.json     the supervisor's state (monitor.hpp), rewritten each second
//   checkpoints/    one sim checkpoint per run, written every few snapshots
//   packing.h5      with study.shared_fill: the packing every run starts from
//   logs/           each process's output
//   runs/RUN_ID/    with an external engine (external.hpp): the run's directory, where the
//                   engine runs (its dump, plate.stl, engine.log)
// Run again on the same OUT, it resumes: runs that completed (or were stopped
// once converged) are kept, the others continue from their checkpoints (a run
// without one starts again; the sim is deterministic, so the collector drops
// what it already has; an external engine's run starts again from its beginning).
// The stages talk over ipc sockets in /tmp.
#include <atomic>
#include <filesystem>
#include <optional>
#include <string>

#include "siloflow/study/spec.hpp"

namespace spdlog {
class logger;
}
namespace zmq {
class context_t;
}

namespace siloflow::study {

// The study a directory holds (OUT/study.toml), or nullopt for a new directory.
// Throws std::invalid_argument when OUT holds a recording but no study.toml.
std::optional<StudySpec> stored_study(const std::filesystem::path& out);

// Throws std::invalid_argument, naming the keys, when `spec` differs from the
// study stored in `out` in more than study.parallel and study.status_seconds.
void check_resumable(const StudySpec& stored, const StudySpec& spec, const std::filesystem::path& out);

struct SupervisorOptions {
  std::filesystem::path out = "siloflow-study";
  std::string http = "127.0.0.1:8470";  // the live page (HOST:PORT; port 0 any; "off" none)
  bool resuming = false;                // `out` holds this study (stored_study)
};

// Runs (or resumes) the validated study; returns the exit status: 0 done; 2 some
// runs failed; 130 interrupted (`stop`); 1 no report, every run failed, or a stage
// kept dying. Prints the result (g lambda, k2, notes) on stdout.
int run_study(const StudySpec& spec, const SupervisorOptions& options, spdlog::logger& log, zmq::context_t& zmq,
              const std::atomic<bool>& stop);

}  // namespace siloflow::study
