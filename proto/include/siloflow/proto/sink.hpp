#pragma once
// One interface behind every consumer of pipeline messages: the ZeroMQ stream to
// the collector, the lossy monitor publisher, the collector's HDF5 recorder, the
// memory sink of the tests and the null sink of the benchmarks. Sources (the
// sim, replay, import-dump) emit through proto::RunStream (run_stream.hpp), which
// stamps the sequence numbers; the collector hands received messages on as they
// came.
//
// write() is public and final: it checks the message (a run id, a known kind),
// counts it and calls the private do_write(). Sinks throw for failures the run
// cannot continue past (an unwritable file); expected conditions (a monitor
// that fell behind) are the sink's business and do not throw.
#include <cstdint>
#include <string>
#include <vector>

#include "siloflow/proto/codec.hpp"

namespace siloflow::proto {

class Sink {
 public:
  virtual ~Sink() = default;
  Sink() = default;
  Sink(const Sink&) = delete;
  Sink& operator=(const Sink&) = delete;

  void write(const MessageView& m);
  virtual void flush() {}  // make everything written so far durable / delivered

  std::uint64_t messages() const { return messages_; }
  std::uint64_t bytes() const { return bytes_; }

 private:
  virtual void do_write(const MessageView& m) = 0;
  std::uint64_t messages_ = 0;
  std::uint64_t bytes_ = 0;
};

// Drops everything (benchmarks: the cost of building messages alone).
class NullSink final : public Sink {
  void do_write(const MessageView&) override {}
};

// Keeps an owned, encoded copy of every message (tests; replays into other sinks).
class MemorySink final : public Sink {
 public:
  struct Stored {
    std::vector<std::byte> header;
    std::vector<std::vector<std::byte>> arrays;
    std::vector<Frame> frames() const;  // views for decode()
  };
  const std::vector<Stored>& stored() const { return stored_; }
  std::vector<MessageView> decoded() const;  // views into stored(); throws if any fails to decode

 private:
  void do_write(const MessageView& m) override;
  std::vector<Stored> stored_;
};

// Writes to several sinks in order.
class FanoutSink final : public Sink {
 public:
  void add(Sink& s) { sinks_.push_back(&s); }
  void flush() override {
    for (auto* s : sinks_) s->flush();
  }

 private:
  void do_write(const MessageView& m) override {
    for (auto* s : sinks_) s->write(m);
  }
  std::vector<Sink*> sinks_;
};

}  // namespace siloflow::proto
