#include "siloflow/proto/run_stream.hpp"

namespace siloflow::proto {

void RunStream::start(const RunInfo& info) {
  if (token_.empty()) token_ = info.token.empty() ? make_run_token() : info.token;
  RunInfo signed_info = info;
  signed_info.token = token_;
  const std::string body = run_info_json(signed_info);
  MessageView m = body_message(Kind::run_start, run_id_, body);
  m.seq = 0;  // a restarted run announces itself again with the same number
  if (next_ == 0) next_ = 1;
  sink_.write(m);
}

void RunStream::snapshot(const SnapshotHeader& h, const SnapshotArrays& a) {
  std::string body;
  MessageView m = snapshot_message(run_id_, h, a, body);
  m.seq = next_++;
  sink_.write(m);
}

void RunStream::heartbeat(const Heartbeat& h) {
  const std::string body = heartbeat_body(h);
  MessageView m = body_message(Kind::heartbeat, run_id_, body);
  m.seq = next_ == 0 ? 0 : next_ - 1;
  sink_.write(m);
}

void RunStream::end(const RunEnd& e) {
  const std::string body = run_end_json(e);
  MessageView m = body_message(Kind::run_end, run_id_, body);
  m.seq = next_++;
  sink_.write(m);
}

}  // namespace siloflow::proto
