#include "siloflow/study/analyze_config.hpp"

#include <chrono>

#include "siloflow/analyzer/config.hpp"
#include "siloflow/collector/config.hpp"
#include "siloflow/collector/recorded_fields.hpp"
#include "siloflow/collector/recording.hpp"

namespace siloflow::study {
namespace {

constexpr std::string_view kLister = "siloflow analyze --list-keys";

class RecordingRuns final : public analyzer::RecordedRuns {
 public:
  RecordingRuns(const std::string& path, const collector::BinningSpec& binning, spdlog::logger& log)
      : path_(path), rec_(path), binning_(binning), log_(log) {}
  const std::string& path() const override { return path_; }
  std::vector<std::string> run_ids() const override { return rec_.run_ids(); }
  std::optional<proto::FieldUpdate> stored_fields(const std::string& id) const override {
    return collector::stored_fields(rec_, id);
  }
  proto::FieldUpdate rebuilt_fields(const std::string& id, const std::atomic<bool>& stop) const override {
    using Clock = std::chrono::steady_clock;
    auto t = Clock::now();
    auto u = collector::rebuild_fields(rec_, id, binning_, stop, [&](std::uint64_t done, std::uint64_t total) {
      if (Clock::now() - t > std::chrono::seconds(10)) {
        log_.info("analyzer: run {}: {} of {} snapshots", id, done, total);
        t = Clock::now();
      }
    });
    log_.info("analyzer: run {}: fields from {} recorded snapshots", id, rec_.snapshots(id));
    return u;
  }

 private:
  std::string path_;
  collector::RecordingReader rec_;
  collector::BinningSpec binning_;
  spdlog::logger& log_;
};

}  // namespace

const std::vector<common::ConfigKey<AnalyzeConfig>>& analyze_keys() {
  static const auto keys = [] {
    auto v = common::lift_keys(analyzer::analyzer_keys(), &AnalyzeConfig::analyzer);
    for (auto& b : common::lift_keys(collector::binning_keys(), &AnalyzeConfig::binning)) v.push_back(std::move(b));
    return v;
  }();
  return keys;
}

void apply_toml(AnalyzeConfig& c, std::string_view text, std::string_view origin) {
  common::apply_toml(analyze_keys(), c, text, origin, kLister);
}

void apply_override(AnalyzeConfig& c, std::string_view assignment) {
  common::apply_override(analyze_keys(), c, assignment, kLister);
}

void validate(const AnalyzeConfig& c) {
  analyzer::validate(c.analyzer);
  collector::validate(c.binning);
}

analyzer::OpenRecording open_recordings(const collector::BinningSpec& binning, spdlog::logger& log) {
  return [binning, &log](const std::string& path) -> std::unique_ptr<analyzer::RecordedRuns> {
    return std::make_unique<RecordingRuns>(path, binning, log);
  };
}

}  // namespace siloflow::study
