// Writes a seed corpus for fuzz_decode: valid messages of every kind, framed as
// the fuzz target reads them (each frame prefixed by its 2-byte length).
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "siloflow/proto/sink.hpp"

int main(int argc, char** argv) {
  using namespace siloflow::proto;
  const std::string dir = argc > 1 ? argv[1] : ".";
  MemorySink mem;
  RunStream rs(mem, "seed-run");
  RunInfo info;
  info.run_id = "seed-run";
  rs.start(info);
  Snapshot s;
  for (int i = 0; i < 8; ++i) {
    s.id.push_back(i);
    for (auto* v : {&s.x, &s.y, &s.z, &s.vx, &s.vy, &s.vz}) v->push_back(0.001 * i);
    s.radius.push_back(5e-4);
  }
  s.header.count = 8;
  rs.snapshot(s.header, arrays_of(s));
  rs.heartbeat({1, 0.1, 2});
  rs.end({});
  int k = 0;
  for (const auto& m : mem.stored()) {
    std::ofstream out(dir + "/seed" + std::to_string(k++), std::ios::binary);
    for (const auto& f : m.frames()) {
      const std::uint16_t len = static_cast<std::uint16_t>(f.size());
      out.write(reinterpret_cast<const char*>(&len), 2);
      out.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
    }
  }
  std::printf("wrote %d seeds to %s\n", k, dir.c_str());
}
