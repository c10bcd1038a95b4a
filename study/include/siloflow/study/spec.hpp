#pragma once
// StudySpec: the validated description of a study (one sim per aperture radius
// through one collector and one analyzer), apart from the supervisor that runs it
// (supervisor.hpp). Built from a shipped preset (studies/*.toml, embedded) or a
// TOML file, plus `--set key=value` overrides. A study file has:
//   [study]    the keys below (`siloflow study --list-keys`)
//   [sim...]   sim keys applied to every run, as nested tables ([sim.material] friction = 0.4)
//   [analyze]  analyzer keys without the prefix (the precision wanted: v0_rel_err, W_rel_err, ...)
//   [binning]  binning keys, given to the collector and the analyzer
//   [collect]  collector keys without the prefix
//   [external] with study.engine = "liggghts" or "lammps": the external code's input and
//              the silo its dump describes (external.hpp); [sim] then does not apply
// Those tables become the string arrays sim_set, analyze_set, collect_set. Keys
// the study sets itself (endpoints, the radius, the time limit, the recording,
// checkpoints) are refused there, naming the study key to use instead.
#include <string>
#include <string_view>
#include <vector>

#include "siloflow/common/key_table.hpp"
#include "siloflow/study/external.hpp"

namespace siloflow::study {

struct StudySpec {
  std::string name = "study";           // run ids are NAME-R<R/d>
  std::string engine = "siloflow";      // who runs each radius: siloflow's sim, or an external code (external.hpp)
  std::string sim_preset = "quick-2d";  // the sim preset every run starts from
  std::string sim_config;               // or a sim TOML file (instead of the preset)
  std::vector<double> radii_d{4, 5, 6, 7, 8};
  double discharge_time = 1.5;    // [s] each run's simulated time limit after the aperture opens
  int parallel = 0;               // sims at once; 0 = cores / threads_per_sim (or / external.mpi_ranks)
  int threads_per_sim = 1;        // 0 = all cores (and then one sim at a time by default)
  bool stop_converged = true;     // stop a run once its estimates have converged
  int checkpoint_snapshots = 10;  // a checkpoint every this many snapshots (resume; 0 = only at the end)
  bool shared_fill = false;       // fill and settle one packing (OUT/packing.h5) and start every run from it
  double status_seconds = 2;      // wall seconds between redraws of the progress view
  std::vector<std::string> sim_set, collect_set, analyze_set;  // key=value for each stage
  ExternalSpec external;                                       // study.engine other than siloflow
};

// One run of a study: its radius and id.
struct StudyRun {
  double R_d;
  std::string id;  // NAME-R<R/d>
};
std::vector<StudyRun> study_runs(const StudySpec& s);

// The shipped presets (studies/*.toml); the default is "quick-2d".
std::vector<std::string> study_preset_names();
std::string study_preset_text(std::string_view name);     // throws listing the known presets
std::string study_preset_summary(std::string_view name);  // the first sentence of its leading comment

// Applies a study TOML document; `origin` names it in errors.
void apply_study_toml(StudySpec& s, std::string_view text, std::string_view origin);
// "study.key=value"
void apply_study_override(StudySpec& s, std::string_view assignment);
// Throws std::invalid_argument naming the key and what is allowed. The stage
// keys are checked by the stages' own validation, in this process, so a typo
// is found before any process starts.
void validate(const StudySpec& s);

// The resolved study as a [study] TOML document (stored as OUT/study.toml; a
// resumed study reads it back), and its keys that differ between two specs.
std::string to_toml(const StudySpec& s);
std::vector<std::string> changed_keys(const StudySpec& a, const StudySpec& b);

// `--list-keys`
// The [study] key table (--list-keys).
const std::vector<common::ConfigKey<StudySpec>>& study_keys();

// The arguments of `siloflow sim` for one run (after the binary's name).
struct SimLaunch {
  std::string endpoint;    // the collector's ingest endpoint
  std::string checkpoint;  // io.checkpoint_file
  bool restart = false;    // continue from that checkpoint (io.restart_file)
  std::string init_file;   // start from this packing (io.init_file; study.shared_fill)
  std::string progress;    // io.progress_file (the views show its phase and ETA)
};
std::vector<std::string> sim_arguments(const StudySpec& s, const StudyRun& run, const SimLaunch& l);
// The arguments of the `siloflow sim` that fills and settles the shared packing
// (study.shared_fill): the study's sim settings, aperture closed, no streaming,
// the settled state written to `state_file`.
std::vector<std::string> fill_arguments(const StudySpec& s, const std::string& state_file, int threads,
                                        const std::string& progress_file = "");

}  // namespace siloflow::study
