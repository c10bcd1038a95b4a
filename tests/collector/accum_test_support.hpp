#pragma once
// Helpers for the collector's accumulator tests: synthetic snapshots.
#include <cstdint>
#include <vector>

#include "siloflow/proto/messages.hpp"

namespace siloflow::collector::testing {

struct Snap {
  std::vector<std::int64_t> id;
  std::vector<double> x, y, z, vz, radius;
  void push(double px, double py, double pz, double pvz) {
    id.push_back(static_cast<std::int64_t>(id.size()));
    x.push_back(px);
    y.push_back(py);
    z.push_back(pz);
    vz.push_back(pvz);
  }
  void push(double px, double py, double pz, double pvz, double prad) {
    push(px, py, pz, pvz);
    radius.push_back(prad);
  }
  std::size_t size() const { return z.size(); }
  // vx, vy are not used by the accumulator: they alias vz (same length).
  proto::SnapshotArrays arrays() const { return {id, x, y, z, vz, vz, vz, radius}; }
};

inline proto::SnapshotHeader header(double t, std::int64_t crossed = 0, double crossed_mass = 0) {
  proto::SnapshotHeader h;
  h.time = t;
  h.discharge_time = t;
  h.crossed = crossed;
  h.crossed_mass = crossed_mass;
  return h;
}

}  // namespace siloflow::collector::testing
