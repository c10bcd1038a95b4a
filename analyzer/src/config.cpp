#include "siloflow/analyzer/config.hpp"

namespace siloflow::analyzer {

using common::config_key;
using S = AnalyzerSpec;

const std::vector<AnalyzerKey>& analyzer_keys() {
  // one key per line: a table
  // clang-format off
  static const std::vector<AnalyzerKey> k = [] {
    std::vector<AnalyzerKey> v{
        config_key<S>("analyze.fields", "-", "the collector's field publisher", [](S& s) -> auto& { return s.fields; }),
        config_key<S>("analyze.requests", "-", "the collector's request socket (late join, stop controls)", [](S& s) -> auto& { return s.requests; }),
        config_key<S>("analyze.server_key", "-", "the collector's CURVE public key (file or Z85) for a remote collector", [](S& s) -> auto& { return s.server_key; }),
        config_key<S>("analyze.client_key", "-", "this analyzer's CURVE key pair file, for a collector with an allow-list", [](S& s) -> auto& { return s.client_key; }),
        config_key<S>("analyze.out", "-", "output directory for report.json, fields.json and the plots; empty = none", [](S& s) -> auto& { return s.out; }),
        config_key<S>("analyze.plots", "-", "make the plots (PNG and SVG) when the analysis ends", [](S& s) -> auto& { return s.plots; }),
        config_key<S>("analyze.python", "-", "Python 3 with numpy and matplotlib for the plots; empty = /usr/bin/python3", [](S& s) -> auto& { return s.python; }),
        config_key<S>("analyze.update_seconds", "s", "re-analyse, print and rewrite the report at most this often", [](S& s) -> auto& { return s.update_seconds; }),
        config_key<S>("analyze.stop_converged", "-", "tell a converged run's sim to stop (control message through the collector)", [](S& s) -> auto& { return s.stop_converged; }),
        config_key<S>("analyze.exit_after_runs", "-", "exit once this many runs have ended; 0 = run until stopped", [](S& s) -> auto& { return s.exit_after_runs; }),
        config_key<S>("analyze.exit_when_idle", "s", "exit when no field update came for this long; 0 = never", [](S& s) -> auto& { return s.exit_when_idle; }),
        config_key<S>("analyze.runs", "-", "--from: analyse only these run ids, [\"ID\", ...]; [] = every run", [](S& s) -> auto& { return s.runs; }),
        config_key<S>("analyze.stored_fields", "-", "--from: use the fields stored in the recording instead of rebuilding them", [](S& s) -> auto& { return s.stored_fields; }),
        config_key<S>("analyze.derivative_window", "R", "length of the z window of the local polynomial for dv_z/dz (one-sided [0, w] at the aperture)", [](S& s) -> auto& { return s.analysis.derivative_window; }),
        config_key<S>("analyze.derivative_degree", "-", "degree of that polynomial (1-3)", [](S& s) -> auto& { return s.analysis.derivative_degree; }),
        config_key<S>("analyze.aeff_r_max", "R", "a_eff field computed for r up to this", [](S& s) -> auto& { return s.analysis.aeff_r_max; }),
        config_key<S>("analyze.nu_x_max", "R_r", "radial profile (1 - (r/R_r)^2)^nu fitted for 0 < r/R_r <= this", [](S& s) -> auto& { return s.analysis.nu_x_max; }),
        config_key<S>("analyze.collapse_r_max", "R_r", "collapse: bins with r/R_r up to this", [](S& s) -> auto& { return s.analysis.collapse_r_max; }),
        config_key<S>("analyze.collapse_z_max", "R", "collapse: bins with z/R up to this", [](S& s) -> auto& { return s.analysis.collapse_z_max; }),
        config_key<S>("analyze.collapse_degree_r", "-", "master curve: polynomial degree in (r/R_r)^2", [](S& s) -> auto& { return s.analysis.collapse_degree_r; }),
        config_key<S>("analyze.collapse_degree_z", "-", "master curve: polynomial degree in z/R_z", [](S& s) -> auto& { return s.analysis.collapse_degree_z; }),
        config_key<S>("analyze.k2_scan_min", "-", "k2 scan of the collapse: lowest value", [](S& s) -> auto& { return s.analysis.k2_scan_min; }),
        config_key<S>("analyze.k2_scan_max", "-", "k2 scan of the collapse: highest value", [](S& s) -> auto& { return s.analysis.k2_scan_max; }),
        config_key<S>("analyze.k2_scan_step", "-", "k2 scan of the collapse: step", [](S& s) -> auto& { return s.analysis.k2_scan_step; }),
        config_key<S>("analyze.v0_rel_err", "-", "a run has converged when err v_z(0,0) / |v_z(0,0)| is below this", [](S& s) -> auto& { return s.analysis.v0_rel_err; }),
        config_key<S>("analyze.W_rel_err", "-", "... and err W / W is below this", [](S& s) -> auto& { return s.analysis.W_rel_err; }),
        config_key<S>("analyze.min_batches", "-", "... and its errors come from at least this many batches", [](S& s) -> auto& { return s.analysis.min_batches; }),
        config_key<S>("analyze.min_snapshots", "-", "... and at least this many snapshots were averaged (batches longer than the correlation time)", [](S& s) -> auto& { return s.analysis.min_snapshots; }),
        config_key<S>("analyze.g_lambda_rel_err", "-", "the study has converged when err(g lambda) / g lambda is below this", [](S& s) -> auto& { return s.analysis.g_lambda_rel_err; }),
        config_key<S>("analyze.k2_abs_err", "-", "... and err(k2) is below this", [](S& s) -> auto& { return s.analysis.k2_abs_err; }),
    };
    return v;
  }();
  // clang-format on
  return k;
}

void apply_toml(AnalyzerSpec& spec, std::string_view text, std::string_view origin) {
  common::apply_toml(analyzer_keys(), spec, text, origin, "siloflow analyze --list-keys");
}

void apply_override(AnalyzerSpec& spec, std::string_view assignment) {
  common::apply_override(analyzer_keys(), spec, assignment, "siloflow analyze --list-keys");
}

}  // namespace siloflow::analyzer
