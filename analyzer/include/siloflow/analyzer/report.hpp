#pragma once
// The analyzer's outputs (docs/report.md is their reference):
//   report.json  the estimates of every run and of the study (SPEC section 4
//                keys and more), each value with its error; a quantity that
//                cannot be estimated is null, and `notes` says why;
//   fields.json  per run the grid and the fields the plots draw (v_z, f,
//                a_eff with errors), cropped to r <= 2.5 R, z <= 3 R_z.
// Both are written atomically (a temporary file renamed over the old one), so a
// reader never sees half a file.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "siloflow/analyzer/analysis_spec.hpp"
#include "siloflow/analyzer/study_analysis.hpp"

namespace siloflow::analyzer {

inline constexpr int kReportVersion = 1;

struct ReportMeta {
  std::string source;  // "live: <endpoint>" or the recording's path
  std::string code_version;
};

nlohmann::json report_json(const StudyAnalysis& s, const AnalysisSpec& spec, const ReportMeta& meta);
nlohmann::json fields_json(const StudyAnalysis& s);

// Writes DIR/report.json and DIR/fields.json (DIR is created). Throws
// std::runtime_error naming the file when it cannot.
void write_report(const std::string& dir, const StudyAnalysis& s, const AnalysisSpec& spec, const ReportMeta& meta);

}  // namespace siloflow::analyzer
