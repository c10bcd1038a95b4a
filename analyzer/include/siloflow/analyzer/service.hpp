#pragma once
// The analyzer behind `siloflow analyze`: live from a collector, or once from a
// recording.
//
// Live: a SUB socket on the collector's field publisher and a DEALER on its
// request socket. At start (and again when no update came for a while) it sends
// field_request and gets every run's current fields at once, so it may start
// before, with or after the collector. It keeps each run's latest fields (by
// snapshots received), and at most every `update_seconds` re-analyses the runs
// that changed and the study, prints the table and rewrites the report. With
// `stop_converged`, a run whose estimates reached the precision asked for
// (AnalysisSpec) is sent a control {"command": "stop"} through the collector,
// once; the sim ends its run with reason "stopped". Off by default.
//
// From a recording: every run's fields are rebuilt from its recorded snapshots
// (RecordedRuns, implemented by the front end with the collector's own
// accumulator, so a recording gives the live report), or taken as recorded
// (`stored_fields`).
//
// Either way the outputs are report.json and fields.json in `out` (report.hpp)
// and, with `plots`, the figures made by siloflow_plots.py (Python 3 with
// numpy and matplotlib; their absence is a warning, the report stands).
#include <atomic>
#include <cstdint>
#include <string>

#include "siloflow/analyzer/analysis_spec.hpp"
#include "siloflow/analyzer/recorded_runs.hpp"
#include "siloflow/analyzer/study_analysis.hpp"

namespace spdlog {
class logger;
}
namespace zmq {
class context_t;
}

namespace siloflow::analyzer {

struct AnalyzerSpec {
  std::string fields = "private://fields";      // the collector's field publisher
  std::string requests = "private://requests";  // the collector's request socket
  std::string server_key;                       // the collector's CURVE public key (file or Z85), for a remote one
  std::string client_key;                       // this analyzer's CURVE key pair, for a collector with an allow-list
  std::string out = "siloflow-analysis";        // output directory ("" = none)
  bool plots = true;
  std::string python = "";           // interpreter for the plots; "" = /usr/bin/python3, else python3
  double update_seconds = 2.0;       // re-analysis at most this often [s]
  bool stop_converged = false;       // tell converged runs' sims to stop
  std::string control_key;           // the collector's control key file (its stops carry the key)
  std::int64_t exit_after_runs = 0;  // exit once this many runs have ended (0: until stopped)
  double exit_when_idle = 0;         // exit after this long without an update [s] (0: never)
  std::string code_version;
  AnalysisSpec analysis;
  bool stored_fields = false;     // --from: use the recorded fields instead
  std::vector<std::string> runs;  // --from: analyse only these run ids (empty: all)
};
void validate(const AnalyzerSpec& s);

// Live; returns the last analysis when stopped or an exit rule is met.
StudyAnalysis run_live(zmq::context_t& ctx, const AnalyzerSpec& spec, spdlog::logger& log,
                       const std::atomic<bool>& stop);
// Once, from one or more recordings: every run of each, in the order given (a study
// extended later by another study's runs is analysed whole); a run id found in several
// is taken from the last one given (a radius run again replaces the first try; the log
// says so). std::runtime_error for a missing or unreadable file.
// Each recording is opened with `open`.
StudyAnalysis run_from_recordings(const std::vector<std::string>& paths, const OpenRecording& open,
                                  const AnalyzerSpec& spec, spdlog::logger& log, const std::atomic<bool>& stop);

// The table `siloflow analyze` prints (one line per run, then the study).
std::string summary_table(const StudyAnalysis& s);

// Makes the figures in `dir` from its report.json and fields.json; returns
// false (and logs why) when the plotting script cannot run.
bool make_plots(const std::string& dir, const AnalyzerSpec& spec, spdlog::logger& log);

}  // namespace siloflow::analyzer
