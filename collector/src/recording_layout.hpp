#pragma once
// The layout of a recording that writer (recorder.cpp) and reader
// (recording_reader.cpp) share (docs/hdf5-layout.md): run ids as link names under
// /runs, the per-snapshot columns, the per-grain datasets, and the seq fill value
// that marks a snapshot entry not recorded. Internal to the collector.
#include <hdf5.h>

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include "siloflow/common/hdf5.hpp"

namespace siloflow::collector::recording_layout {

using common::hdf5::H5Type;

// seq of a snapshot not (yet) recorded: the fill value of the seq datasets.
inline constexpr std::uint64_t kUncommittedSeq = std::numeric_limits<std::uint64_t>::max();

// Run ids become link names under /runs: '%', '/' escaped ("." alone too).
inline std::string escape(const std::string& run_id) {
  if (run_id == ".") return "%2E";
  std::string s;
  for (const char c : run_id) {
    if (c == '%')
      s += "%25";
    else if (c == '/')
      s += "%2F";
    else
      s += c;
  }
  return s;
}

// Run ids are link names under /runs with '%' and '/' escaped (escape).
inline std::string unescape(std::string_view link) {
  std::string s;
  for (std::size_t i = 0; i < link.size(); ++i) {
    if (link[i] == '%' && i + 2 < link.size()) {
      const std::string_view hex = link.substr(i + 1, 2);
      if (hex == "25")
        s += '%';
      else if (hex == "2F")
        s += '/';
      else if (hex == "2E")
        s += '.';
      else {
        s += link[i];
        continue;
      }
      i += 2;
    } else {
      s += link[i];
    }
  }
  return s;
}

struct Row {  // the per-snapshot entries of one snapshot
  std::uint64_t seq;
  std::int64_t step;
  double time, discharge_time;
  std::uint64_t count;
  std::int64_t crossed;
  double crossed_mass;
  std::uint64_t offset;
};

enum Column { kSeq, kStep, kTime, kDischargeTime, kCount, kCrossed, kCrossedMass, kOffset, kColumns };
struct ColumnSpec {
  const char* name;
  hid_t (*file_type)();
  const char* units;
  const char* description;
};
inline const std::array<ColumnSpec, kColumns> kColumnSpecs = {{
    {"seq", H5Type<std::uint64_t>::file, "1",
     "message sequence number of the snapshot; 2^64-1 (the fill value) marks an entry not recorded"},
    {"step", H5Type<std::int64_t>::file, "1", "DEM step of the snapshot"},
    {"time", H5Type<double>::file, "s", "simulated time"},
    {"discharge_time", H5Type<double>::file, "s", "time since the aperture opened"},
    {"count", H5Type<std::uint64_t>::file, "1", "grains in the snapshot (rows of the per-grain datasets)"},
    {"crossed", H5Type<std::int64_t>::file, "1", "net grains through z = 0 downwards since the previous snapshot"},
    {"crossed_mass", H5Type<double>::file, "kg", "mass of the crossed grains"},
    {"offset", H5Type<std::uint64_t>::file, "1", "row of the snapshot's first grain in the per-grain datasets"},
}};

// The per-grain datasets are (rows x 1), both dimensions unlimited (version 2; 1-D in
// version 1 files, which are still read and appended to). Why: with one unlimited
// dimension HDF5 indexes a dataset's chunks with an extensible array, whose data blocks
// outgrow a 4 kB page past ~4,000 chunks (one chunk per snapshot in `siloflow collect`);
// the kernel copies a write() into the page cache a page at a time, so a SIGKILL inside
// one can leave such a block half new, half old, and its checksum then fails for ever.
// With two unlimited dimensions the index is a v2 B-tree of 2 kB nodes, which in the
// file's paged space never straddle a page (Recording.GrainChunksAreIndexedByBTree).
inline constexpr int kGrainRank = 2;

// Offsets and counts of (rows x 1) selections and extents. A 1-D dataset reads only the
// first element, so the same arrays serve both ranks.
inline std::array<hsize_t, 2> rows(hsize_t n) { return {n, 1}; }
inline std::array<hsize_t, 2> at(hsize_t first) { return {first, 0}; }

enum Grain { kId, kX, kY, kZ, kVx, kVy, kVz, kGrains };
struct GrainSpec {
  const char* name;
  const char* units;
  const char* description;
};
inline const std::array<GrainSpec, kGrains> kGrainSpecs = {{
    {"id", "1", "grain id"},
    {"x", "m", "grain centre x"},
    {"y", "m", "grain centre y (0 in 2D)"},
    {"z", "m", "grain centre z, height above the aperture plane"},
    {"vx", "m/s", "grain velocity x"},
    {"vy", "m/s", "grain velocity y"},
    {"vz", "m/s", "grain velocity z (negative: falling)"},
}};
inline const GrainSpec kRadiusSpec = {"radius", "m",
                                      "grain radius; NaN (the fill value) for snapshots sent without radii"};

}  // namespace siloflow::collector::recording_layout
