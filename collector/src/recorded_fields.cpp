#include "siloflow/collector/recorded_fields.hpp"

#include "siloflow/collector/accumulator.hpp"

namespace siloflow::collector {

proto::FieldUpdate rebuild_fields(const RecordingReader& rec, const std::string& run_id, const BinningSpec& binning,
                                  const std::atomic<bool>& stop,
                                  const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
  proto::FieldUpdate u;
  u.run = rec.run_info(run_id);
  u.run_ended = rec.run_end(run_id).has_value();
  RunAccumulator acc(binning, u.run);
  const auto n = rec.snapshots(run_id);
  for (std::uint64_t i = 0; i < n && !stop; ++i) {
    const auto snap = rec.snapshot(run_id, i);
    acc.add(snap.seq, snap.header, proto::arrays_of(snap));
    if (progress) progress(i + 1, n);
  }
  u.fields = acc.fields();
  return u;
}

std::optional<proto::FieldUpdate> stored_fields(const RecordingReader& rec, const std::string& run_id) {
  auto f = rec.fields(run_id);
  if (!f) return std::nullopt;
  proto::FieldUpdate u;
  u.run = rec.run_info(run_id);
  u.run_ended = rec.run_end(run_id).has_value();
  u.fields = std::move(*f);
  return u;
}

}  // namespace siloflow::collector
