#pragma once
// A study whose runs are an external DEM code's (study.engine = "liggghts" or
// "lammps"): for each radius the supervisor runs
//   siloflow attach --dump RUN_DIR/DUMP ... -- [mpirun -np N] ENGINE -in INPUT -var R ... -var dump ...
// in OUT/runs/RUN_ID/, so the same collector, analyzer, live page, convergence stop and
// report serve it as serve siloflow's own sims (docs/external-engines.md).
//
// The input is a plain input of the engine, runnable by hand; the study gives it, as
// `-var NAME VALUE` (index variables: the command line's win over the input's own
// `variable NAME index DEFAULT`):
//   R      aperture radius [m]          R_d   the same in grain diameters
//   H      silo radius / half-width [m] d     grain diameter [m]
//   dump   the dump it must write (absolute path; external.dump in the run's directory)
//   plate  (3D) an STL plate in z = 0 with the hole of radius R, out to H + d/2 (plate_stl.hpp)
//   tdis   study.discharge_time [s]     run_id, here (the input's directory), and external.vars
//   stopfile  with external.stop_file: the file whose creation asks the input to stop
// A run that did not end is run again from its start when the study resumes (an
// external code has no siloflow checkpoint); the collector keeps what it recorded and
// takes the frames after it (the same input on the same ranks repeats its trajectory).
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace siloflow::study {

struct ExternalSpec {
  std::string input;                 // the engine's input file (relative to the study file)
  std::vector<std::string> command;  // the engine's executable and options; empty: the engine's default
  int mpi_ranks = 1;                 // > 1: under `mpirun -np N`
  std::string mpirun = "mpirun";     // the MPI launcher
  std::vector<std::string> vars;     // NAME=VALUE, more -var for the input
  std::string dump = "dump.silo";    // the dump the input writes, in the run's directory (or 'dump.*.txt')
  // the silo as the dump describes it (import-dump's options)
  int dim = 3;
  double d = 1e-3;                      // grain diameter [m]
  double silo_radius_d = 10;            // H [d]
  double density = 2500;                // [kg/m^3] (a dump's mass column takes precedence)
  double gravity = 9.81;                // [m/s^2]
  double dt = 0;                        // [s] the engine's time step (dump timesteps -> times)
  std::vector<double> center{0, 0, 0};  // the aperture's centre in the dump's coordinates [m]
  std::int64_t open_step = 0;           // timestep at which the input opens the aperture
  double stop_grace = 30;               // [s] the engine has to end after a stop, before SIGTERM
  std::string stop_file;                // on a stop, create this file in the run's directory first
                                        // (-var stopfile PATH; LAMMPS: fix halt ... is_file()); empty: SIGINT
};

// The engines a study can run (study.engine), one explicit table.
struct EngineModel {
  std::string_view name;
  std::string_view description;
  std::vector<std::string> command;  // the default command; empty for siloflow's own sims
};
const std::vector<EngineModel>& engine_models();
const EngineModel& find_engine_model(std::string_view name);  // throws naming the known engines

struct StudySpec;
struct StudyRun;
bool is_external(const StudySpec& s);
// Throws std::invalid_argument naming the key and what is allowed.
void validate_external(const StudySpec& s);
// The engine's command line for a run (after `attach ... --`).
std::vector<std::string> engine_command(const StudySpec& s, const StudyRun& run, const std::filesystem::path& run_dir);
// The arguments of `siloflow attach` for a run (after the binary's name); its progress
// (for the study's views) in `progress_file` unless empty.
std::vector<std::string> attach_arguments(const StudySpec& s, const StudyRun& run, const std::string& endpoint,
                                          const std::filesystem::path& run_dir, const std::string& progress_file = "");
// Where a run's attach keeps its run token (`attach --token-file`): beside the run's
// directory (OUT/runs/ID.token), which a rerun makes afresh, so that a rerun after a
// collector restart may continue its run in the recording and no other client may.
std::filesystem::path external_token_file(const std::filesystem::path& run_dir);
// Makes the run's directory afresh (an earlier attempt's dump would be read first) and
// writes its plate (3D).
void prepare_external_run(const StudySpec& s, const StudyRun& run, const std::filesystem::path& run_dir);

}  // namespace siloflow::study
