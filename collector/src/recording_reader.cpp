// RecordingReader: reads a recording made by Recorder (docs/hdf5-layout.md).
//
// The file is opened read-only in SWMR-read mode, which works on a file being
// written and on one whose writer was killed (a plain open refuses such a file:
// "file is already open for write"). A file left in the middle of a non-SWMR
// phase of its writer (marked open for writing, not for SWMR writing) is opened
// with the status flags ignored, as h5clear -s would, without changing it.
//
// A snapshot counts as recorded when its entry of `seq` is stored and is not the
// fill value (the writer stores seq last, after the rest of the snapshot is on
// disk); what lies past that in the other datasets (a killed writer's unflushed
// tail) is not read.
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <type_traits>
#include <utility>

#include "fields_table.hpp"
#include "recording_layout.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/common/hdf5.hpp"

namespace siloflow::collector {
namespace {

// ---------------------------------------------------------------------------
// HDF5 helpers: the shared ones are in siloflow/common/hdf5.hpp. They throw
// std::runtime_error (Hdf5Error among them) with messages that do not name the
// file; the public functions prefix it.

using namespace common::hdf5;
using namespace recording_layout;

std::vector<hsize_t> dims_of(hid_t set, const std::string& what) {
  const Hid space = own(H5Dget_space(set), H5Sclose, "cannot read the shape of " + what);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw std::runtime_error("cannot read the shape of " + what);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

// A column of the recording: 1-D, or rows x 1 (the per-grain datasets of version 2).
bool is_column(const std::vector<hsize_t>& dims) { return dims.size() == 1 || (dims.size() == 2 && dims[1] == 1); }

// Elements [first, first + n) of a column (1-D or rows x 1) (all of it without `n`), as T.
template <class T>
std::vector<T> read_1d(hid_t loc, const std::string& name, hsize_t first = 0, std::optional<hsize_t> n = std::nullopt) {
  const std::string what = "dataset " + path_of(loc, name);
  const Hid set = open_dataset(loc, name);
  const auto dims = dims_of(set.get(), what);
  if (!is_column(dims)) throw std::runtime_error(what + " is neither 1-D nor rows x 1");
  const hsize_t count = n ? *n : dims[0] - std::min(first, dims[0]);
  if (first + count > dims[0])
    throw std::runtime_error(what + " has " + std::to_string(dims[0]) + " elements, needed " +
                             std::to_string(first + count));
  std::vector<T> v(count);
  if (count == 0) return v;
  const Hid file_space = own(H5Dget_space(set.get()), H5Sclose, "cannot read the shape of " + what);
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, at(first).data(), nullptr, rows(count).data(), nullptr),
        "cannot select in " + what);
  const Hid memory_space = own(H5Screate_simple(1, &count, nullptr), H5Sclose, "cannot make a dataspace");
  check(H5Dread(set.get(), H5Type<T>::memory(), memory_space.get(), file_space.get(), H5P_DEFAULT, v.data()),
        "cannot read " + what);
  return v;
}

hsize_t length_of(hid_t loc, const std::string& name) {
  const std::string what = "dataset " + path_of(loc, name);
  const Hid set = open_dataset(loc, name);
  const auto dims = dims_of(set.get(), what);
  if (!is_column(dims)) throw std::runtime_error(what + " is neither 1-D nor rows x 1");
  return dims[0];
}

// A whole dataset of any rank, with its shape.
template <class T> std::vector<T> read_all(hid_t loc, const std::string& name, std::vector<hsize_t>& dims) {
  const std::string what = "dataset " + path_of(loc, name);
  const Hid set = open_dataset(loc, name);
  dims = dims_of(set.get(), what);
  hsize_t count = 1;
  for (const hsize_t d : dims) count *= d;
  std::vector<T> v(count);
  if (count > 0)
    check(H5Dread(set.get(), H5Type<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "cannot read " + what);
  return v;
}

template <class T> T read_scalar(hid_t loc, const std::string& name) {
  std::vector<hsize_t> dims;
  const std::vector<T> v = read_all<T>(loc, name, dims);
  if (v.size() != 1) throw std::runtime_error("dataset " + path_of(loc, name) + " is not a single value");
  return v[0];
}

template <class T> std::optional<T> read_attribute(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) return std::nullopt;
  const std::string what = attribute_what(loc, name);
  const Hid attr = own(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open " + what);
  T value{};
  check(H5Aread(attr.get(), H5Type<T>::memory(), &value), "cannot read " + what);
  return value;
}

std::string text_of(const std::vector<char>& buf) {
  return std::string(buf.data(), std::find(buf.begin(), buf.end(), '\0') - buf.begin());
}

// A scalar fixed-length string dataset.
std::string read_text(hid_t loc, const std::string& name) {
  const std::string what = "dataset " + path_of(loc, name);
  const Hid set = open_dataset(loc, name);
  const Hid stored = own(H5Dget_type(set.get()), H5Tclose, "cannot read the type of " + what);
  if (H5Tget_class(stored.get()) != H5T_STRING || H5Tis_variable_str(stored.get()) != 0)
    throw std::runtime_error(what + " is not a fixed-length string");
  const std::size_t size = H5Tget_size(stored.get());
  const Hid type = string_type(size);
  std::vector<char> buf(size, '\0');
  check(H5Dread(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "cannot read " + what);
  return text_of(buf);
}

// A string attribute, variable-length (as the recorder writes them) or fixed.
std::optional<std::string> read_text_attribute(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) return std::nullopt;
  const std::string what = attribute_what(loc, name);
  const Hid attr = own(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open " + what);
  const Hid stored = own(H5Aget_type(attr.get()), H5Tclose, "cannot read the type of " + what);
  if (H5Tget_class(stored.get()) != H5T_STRING) throw std::runtime_error(what + " is not a string");
  if (H5Tis_variable_str(stored.get()) > 0) {
    const Hid type = variable_string_type(H5Tget_cset(stored.get()));
    char* data = nullptr;
    check(H5Aread(attr.get(), type.get(), &data), "cannot read " + what);
    std::string text = data ? data : "";
    H5free_memory(data);
    return text;
  }
  const std::size_t size = H5Tget_size(stored.get());
  const Hid type = string_type(size);
  std::vector<char> buf(size, '\0');
  check(H5Aread(attr.get(), type.get(), buf.data()), "cannot read " + what);
  return text_of(buf);
}

// Link names of a group in creation order (name order if it has no such index).
std::vector<std::string> links_of(hid_t group) {
  std::vector<std::string> names;
  const auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  hsize_t index = 0;
  if (H5Literate(group, H5_INDEX_CRT_ORDER, H5_ITER_INC, &index, collect, &names) < 0) {
    names.clear();
    index = 0;
    check(H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, &index, collect, &names),
          "cannot list the group " + name_of(group));
  }
  return names;
}

// ---------------------------------------------------------------------------
// Fields: every member with its dataset (fields_table.hpp, shared with the recorder).
using namespace fields_table;

template <class T> std::vector<T> read_bins(hid_t g, const char* name, std::size_t nz, std::size_t nr) {
  if (!has_link(g, name)) return {};
  std::vector<hsize_t> dims;
  std::vector<T> v = read_all<T>(g, name, dims);
  if (dims != std::vector<hsize_t>{nz, nr})
    throw std::runtime_error("dataset " + path_of(g, name) + " is not [nz][nr] = [" + std::to_string(nz) + "][" +
                             std::to_string(nr) + "]");
  return v;
}

proto::Fields read_fields(hid_t run_group, const std::string& run_id) {
  const Hid g = open_group(run_group, "fields");
  proto::Fields f;
  f.run_id = run_id;
  f.dim = static_cast<int>(read_scalar<std::int64_t>(g.get(), "dim"));
  f.r = read_1d<double>(g.get(), "r");
  f.z = read_1d<double>(g.get(), "z");
  f.kernel = read_text(g.get(), "kernel");
  for (const auto& [name, member, units] : kRealFields) f.*member = read_scalar<double>(g.get(), name);
  for (const auto& [name, member, units] : kIntFields) f.*member = read_scalar<std::int64_t>(g.get(), name);
  for (const auto& [name, member] : kFlagFields) f.*member = read_scalar<std::uint8_t>(g.get(), name) != 0;
  for (const auto& [name, member, units] : kRealBins)
    f.*member = read_bins<double>(g.get(), name, f.z.size(), f.r.size());
  for (const auto& [name, member] : kIntBins)
    f.*member = read_bins<std::int64_t>(g.get(), name, f.z.size(), f.r.size());
  return f;
}

// ---------------------------------------------------------------------------
// The index of one run: its metadata and the per-snapshot table.

constexpr const char* kGrainDatasets[] = {"id", "x", "y", "z", "vx", "vy", "vz"};

struct RunIndex {
  RecordedRun rec;
  std::string link;
  std::string run_start_json;
  std::vector<std::uint64_t> seq, count, offset;
  std::vector<std::int64_t> step, crossed;
  std::vector<double> time, discharge_time, crossed_mass;
  bool has_radius = false;
};

RunIndex index_run(hid_t runs_group, const std::string& link) {
  RunIndex r;
  r.link = link;
  const Hid g = open_group(runs_group, link);
  r.rec.run_id = read_text_attribute(g.get(), "run_id").value_or(unescape(link));
  r.run_start_json = read_text(g.get(), "run_start");
  try {
    r.rec.info = proto::parse_run_info(r.run_start_json);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("run " + r.rec.run_id + ": the recorded " + e.what());
  }
  if (r.rec.info.run_id.empty()) r.rec.info.run_id = r.rec.run_id;
  r.rec.last_seq = read_attribute<std::uint64_t>(g.get(), "run_start_seq").value_or(0);
  if (has_link(g.get(), "seq")) {
    r.seq = read_1d<std::uint64_t>(g.get(), "seq");
    std::size_t n = std::find(r.seq.begin(), r.seq.end(), kUncommittedSeq) - r.seq.begin();
    for (const char* name : {"step", "time", "discharge_time", "count", "crossed", "crossed_mass", "offset"})
      n = std::min<std::size_t>(n, length_of(g.get(), name));
    r.step = read_1d<std::int64_t>(g.get(), "step", 0, n);
    r.time = read_1d<double>(g.get(), "time", 0, n);
    r.discharge_time = read_1d<double>(g.get(), "discharge_time", 0, n);
    r.count = read_1d<std::uint64_t>(g.get(), "count", 0, n);
    r.crossed = read_1d<std::int64_t>(g.get(), "crossed", 0, n);
    r.crossed_mass = read_1d<double>(g.get(), "crossed_mass", 0, n);
    r.offset = read_1d<std::uint64_t>(g.get(), "offset", 0, n);
    hsize_t rows = std::numeric_limits<hsize_t>::max();
    for (const char* name : kGrainDatasets) rows = std::min(rows, length_of(g.get(), name));
    r.has_radius = has_link(g.get(), "radius");
    if (r.has_radius) rows = std::min(rows, length_of(g.get(), "radius"));
    while (n > 0 && r.offset[n - 1] + r.count[n - 1] > rows) --n;
    for (auto* v : {&r.seq, &r.count, &r.offset}) v->resize(n);
    for (auto* v : {&r.step, &r.crossed}) v->resize(n);
    for (auto* v : {&r.time, &r.discharge_time, &r.crossed_mass}) v->resize(n);
    r.rec.snapshots = n;
    if (n > 0) {
      r.rec.grains = r.offset[n - 1] + r.count[n - 1];
      r.rec.last_snapshot_seq = r.seq[n - 1];
      r.rec.last_seq = std::max(r.rec.last_seq, r.seq[n - 1]);
    }
  }
  if (has_link(g.get(), "run_end")) {
    r.rec.ended = true;
    const Hid set = open_dataset(g.get(), "run_end");
    r.rec.last_seq = std::max(r.rec.last_seq, read_attribute<std::uint64_t>(set.get(), "seq").value_or(0));
  }
  r.rec.has_fields = has_link(g.get(), "fields");
  return r;
}

// A file access property list: no HDF5 file locks (the writer reopens the file
// while readers hold it; h5py readers' locks must not stop it), and optionally
// the status flags of a killed writer ignored, as h5clear -s does.
Hid reader_fapl(bool ignore_status_flags) {
  Hid fapl = own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot make a file access property list");
  check(H5Pset_file_locking(fapl.get(), 0, 1), "cannot turn off file locking");
  // A SWMR reader reads a metadata block again while its checksum fails (a writer may
  // be half-way through it), sleeping 1, 2, 4, ... ns between tries: HDF5's default of
  // 100 tries waits for ages on a block that stays bad. 20 tries wait ~1 ms in all.
  check(H5Pset_metadata_read_attempts(fapl.get(), 20), "cannot set the metadata read attempts");
  if (ignore_status_flags) {
    hbool_t yes = 1;
    check(H5Pset(fapl.get(), "clear_status_flags", &yes), "cannot set clear_status_flags");
    check(H5Pset(fapl.get(), "skip_eof_check", &yes), "cannot set skip_eof_check");
  }
  return fapl;
}

template <class Body> decltype(auto) naming(const std::string& path, Body&& body) {
  try {
    return body();
  } catch (const std::out_of_range& e) {
    throw std::out_of_range("recording " + path + ": " + e.what());
  } catch (const std::runtime_error& e) { throw std::runtime_error("recording " + path + ": " + e.what()); }
}

}  // namespace

// ---------------------------------------------------------------------------

struct RecordingReader::Impl {
  std::string path;
  Hid file;
  std::int64_t file_version = 0;
  std::vector<RunIndex> runs;

  void open() {
    runs.clear();
    file = Hid();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw std::runtime_error("no such file");
    siloflow::common::hdf5::check_readable(path);
    if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error("not an HDF5 file");
    {
      const Hid fapl = reader_fapl(false);
      const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
      if (id >= 0) file = Hid(id, H5Fclose);
    }
    if (!file) {
      const Hid fapl = reader_fapl(true);
      file = own(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose, "cannot open the file");
    }
    const auto version = read_attribute<std::int64_t>(file.get(), "siloflow_recording_version");
    if (!version) throw std::runtime_error("not a siloflow recording (no attribute siloflow_recording_version of /)");
    if (*version < 1 || *version > kRecordingVersion)
      throw std::runtime_error("recording version " + std::to_string(*version) +
                               "; this siloflow reads versions 1 to " + std::to_string(kRecordingVersion));
    file_version = *version;
    if (!has_link(file.get(), "runs")) return;
    const Hid g = open_group(file.get(), "runs");
    for (const auto& link : links_of(g.get())) runs.push_back(index_run(g.get(), link));
  }

  const RunIndex& find(const std::string& run_id) const {
    for (const auto& r : runs)
      if (r.rec.run_id == run_id) return r;
    std::string known;
    for (const auto& r : runs) known += (known.empty() ? "" : ", ") + r.rec.run_id;
    throw std::runtime_error("no run \"" + run_id + "\" (" + (known.empty() ? "no runs recorded" : "runs: " + known) +
                             ")");
  }

  Hid run_group(const RunIndex& r) const {
    const Hid g = open_group(file.get(), "runs");
    return open_group(g.get(), r.link);
  }
};

RecordingReader::RecordingReader(std::string path) : impl_(std::make_unique<Impl>()) {
  impl_->path = std::move(path);
  const QuietHdf5 quiet;
  naming(impl_->path, [&] { impl_->open(); });
}

RecordingReader::~RecordingReader() {
  if (impl_) {
    const QuietHdf5 quiet;
    impl_->file.close();
  }
}
RecordingReader::RecordingReader(RecordingReader&&) noexcept = default;
RecordingReader& RecordingReader::operator=(RecordingReader&&) noexcept = default;

const std::string& RecordingReader::path() const { return impl_->path; }

std::int64_t RecordingReader::version() const { return impl_->file_version; }

std::vector<std::string> RecordingReader::run_ids() const {
  std::vector<std::string> ids;
  for (const auto& r : impl_->runs) ids.push_back(r.rec.run_id);
  return ids;
}

std::vector<RecordedRun> RecordingReader::runs() const {
  std::vector<RecordedRun> v;
  for (const auto& r : impl_->runs) v.push_back(r.rec);
  return v;
}

bool RecordingReader::has_run(const std::string& run_id) const {
  return std::any_of(impl_->runs.begin(), impl_->runs.end(), [&](const RunIndex& r) { return r.rec.run_id == run_id; });
}

const RecordedRun& RecordingReader::run(const std::string& run_id) const {
  return naming(impl_->path, [&]() -> const RecordedRun& { return impl_->find(run_id).rec; });
}

proto::RunInfo RecordingReader::run_info(const std::string& run_id) const { return run(run_id).info; }

std::string RecordingReader::run_start_json(const std::string& run_id) const {
  return naming(impl_->path, [&] { return impl_->find(run_id).run_start_json; });
}

std::uint64_t RecordingReader::snapshots(const std::string& run_id) const { return run(run_id).snapshots; }

proto::Snapshot RecordingReader::snapshot(const std::string& run_id, std::uint64_t i) const {
  const QuietHdf5 quiet;
  return naming(impl_->path, [&] {
    const RunIndex& r = impl_->find(run_id);
    if (i >= r.rec.snapshots)
      throw std::out_of_range("run " + run_id + " has " + std::to_string(r.rec.snapshots) +
                              " snapshots; there is no snapshot " + std::to_string(i));
    const Hid g = impl_->run_group(r);
    proto::Snapshot s;
    s.run_id = r.rec.run_id;
    s.seq = r.seq[i];
    s.header.step = r.step[i];
    s.header.time = r.time[i];
    s.header.discharge_time = r.discharge_time[i];
    s.header.count = r.count[i];
    s.header.crossed = r.crossed[i];
    s.header.crossed_mass = r.crossed_mass[i];
    const hsize_t first = r.offset[i], n = r.count[i];
    s.id = read_1d<std::int64_t>(g.get(), "id", first, n);
    s.x = read_1d<double>(g.get(), "x", first, n);
    s.y = read_1d<double>(g.get(), "y", first, n);
    s.z = read_1d<double>(g.get(), "z", first, n);
    s.vx = read_1d<double>(g.get(), "vx", first, n);
    s.vy = read_1d<double>(g.get(), "vy", first, n);
    s.vz = read_1d<double>(g.get(), "vz", first, n);
    if (r.has_radius && n > 0) {
      s.radius = read_1d<double>(g.get(), "radius", first, n);
      // rows of snapshots sent without radius hold the fill value NaN
      if (std::all_of(s.radius.begin(), s.radius.end(), [](double v) { return std::isnan(v); })) s.radius.clear();
    }
    return s;
  });
}

std::optional<proto::RunEnd> RecordingReader::run_end(const std::string& run_id) const {
  const QuietHdf5 quiet;
  return naming(impl_->path, [&]() -> std::optional<proto::RunEnd> {
    const RunIndex& r = impl_->find(run_id);
    if (!r.rec.ended) return std::nullopt;
    const Hid g = impl_->run_group(r);
    const std::string json = read_text(g.get(), "run_end");
    try {
      return proto::parse_run_end(json);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("run " + run_id + ": the recorded " + e.what());
    }
  });
}

std::optional<proto::Fields> RecordingReader::fields(const std::string& run_id) const {
  const QuietHdf5 quiet;
  return naming(impl_->path, [&]() -> std::optional<proto::Fields> {
    const RunIndex& r = impl_->find(run_id);
    if (!r.rec.has_fields) return std::nullopt;
    const Hid g = impl_->run_group(r);
    return read_fields(g.get(), r.rec.run_id);
  });
}

void RecordingReader::refresh() {
  const QuietHdf5 quiet;
  naming(impl_->path, [&] { impl_->open(); });
}

}  // namespace siloflow::collector
