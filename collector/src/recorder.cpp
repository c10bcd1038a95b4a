// Recorder: the collector's HDF5 recording (docs/hdf5-layout.md).
//
// How the file stays readable when the writer is killed at any moment:
//
// - The file is written in SWMR mode (latest file format, H5Fstart_swmr_write):
//   HDF5 then writes its metadata in an order that keeps the file consistent on
//   disk at every moment, and readers open it with SWMR read.
// - HDF5's ordering assumes that each write of a metadata block is all or
//   nothing, but a write() that a SIGKILL interrupts stops at a page boundary of
//   the page cache (Linux copies page by page and checks for a fatal signal in
//   between): a block that straddles a page boundary can be left half new, half
//   old, failing its checksum for ever (readers give up on it). So files are
//   made with paged file space (pages of the system page size, at least 4 kB:
//   paged_fcpl()), in which a metadata block smaller than a page never
//   straddles one, and the object headers that are rewritten in place
//   (datasets, groups: /runs too) are smaller than a page. Left exposed: blocks
//   larger than a page, i.e. the extensible-array data blocks of a chunk index
//   past about 4,000 chunks of one dataset, and files made before this change.
// - A SWMR writer cannot create objects. New objects (a run's group, its
//   datasets at its first snapshot, run_end, fields) are created in a short
//   non-SWMR phase: everything pending is flushed, the file is closed and
//   reopened for writing, the new objects are built unlinked (anonymous) and
//   flushed, then linked into their parent, which is one small in-place write of
//   the parent's object header (groups are created with room for their links),
//   and SWMR writing starts again.
// - A snapshot's grain rows go to the file when their chunk fills or at the
//   next flush() (see GrainState); its per-snapshot entries wait in memory for
//   flush(), which writes them and the partial chunks, flushes the file, then
//   writes `seq` and flushes again. So a stored seq entry means its snapshot is
//   whole on disk; seq's fill value (2^64 - 1) marks entries not stored.
//   Readers count a run's snapshots from seq and ignore whatever lies past.
// - HDF5's own file locks are off (a reader's lock, h5py's included, would stop
//   the reopen); instead an open-file-description lock (F_OFD_SETLK) on the file
//   keeps a second Recorder out. The kernel drops it when the process dies.
//
// Reopening (also after a kill): the status flags a killed writer leaves are
// cleared with the file access property "clear_status_flags" (what h5clear -s
// sets; it is registered on the file access class, so H5Pset reaches it from
// the public API), a file shorter than its end of allocation is extended to it,
// and the end of allocation is moved to the end of the file (a killed SWMR
// writer's superblock can lag behind metadata it wrote: what h5clear
// --increment does), and the datasets are cut back to what the reader counts
// as recorded, so appending continues exactly after it.
#include <fcntl.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <utility>

#include "fields_table.hpp"
#include "recording_file.hpp"
#include "recording_layout.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/hdf5.hpp"

namespace siloflow::collector {
namespace {

// Partial chunks are written as raw bytes in the stored (little-endian) types.
static_assert(std::endian::native == std::endian::little, "the recorder writes raw little-endian chunks");

// ---------------------------------------------------------------------------
// HDF5 helpers: the shared ones are in siloflow/common/hdf5.hpp (failures throw Hdf5Error).

using namespace common::hdf5;
using namespace recording_file;
using namespace recording_layout;

// ---------------------------------------------------------------------------
// Fields: every member with its dataset (fields_table.hpp, shared with the reader).
using namespace fields_table;

// Objects cannot be created now, and nothing was changed (not a failure of the recording).
class Busy : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An error message that already names the file (it came from RecordingReader).
class Named : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
constexpr std::size_t kBinArrays = std::size(kRealBins) + std::size(kIntBins);
constexpr std::size_t kMinKernelBytes = 32;

// What decides whether stored fields can be rewritten in place.
struct FieldsLayout {
  std::size_t nr = 0, nz = 0;
  std::array<bool, kBinArrays> present{};
  std::size_t kernel_bytes = 0;  // size of the stored kernel string
};

FieldsLayout layout_of(const proto::Fields& f) {
  FieldsLayout l;
  l.nr = f.r.size();
  l.nz = f.z.size();
  std::size_t k = 0;
  for (const auto& b : kRealBins) l.present[k++] = !(f.*b.member).empty();
  for (const auto& b : kIntBins) l.present[k++] = !(f.*b.member).empty();
  l.kernel_bytes = std::max(kMinKernelBytes, f.kernel.size());
  return l;
}

bool fits(const FieldsLayout& stored, const FieldsLayout& l) {
  return stored.nr == l.nr && stored.nz == l.nz && stored.present == l.present && l.kernel_bytes <= stored.kernel_bytes;
}

// ---------------------------------------------------------------------------

// One per-grain dataset and its last, partly filled chunk, kept in memory in
// the stored representation. Full chunks are written through HDF5's filters
// (H5Dwrite, compressed once); the partial chunk is written at each flush with
// H5Dwrite_chunk, its filters marked as skipped in its chunk record, at the
// same size every time, so HDF5 rewrites it in place. (HDF5's own "don't
// filter partial edge chunks" option is not SIGKILL-safe under SWMR: a chunk
// record can reach the disk compressed while the extent that makes it a full
// chunk has not, and readers then take the compressed bytes for raw ones.)
struct GrainState {
  Hid set;
  std::string name;                // in the run's group
  std::uint64_t chunk_rows = 0;    // the dataset's chunk size, in elements
  std::uint32_t skip_filters = 0;  // filter mask of a chunk written raw: every filter skipped
  hid_t memory_type = -1;          // native type of the stored elements
  std::size_t elem = 8;            // bytes per stored element
  bool real = true;                // float (NaN padding for radius) or integer
  std::vector<std::byte> chunk;    // the partial chunk
  std::uint64_t base = 0;          // first row of the partial chunk (a multiple of the chunk size)
  std::size_t filled = 0;          // rows in the partial chunk
  bool dirty = false;              // rows added since it was last written
};

struct RunState {
  std::string run_id, link;
  proto::RunInfo info;
  std::uint64_t run_start_seq = 0;
  bool has_datasets = false, has_radius = false, ended = false, has_fields = false;
  std::uint64_t committed = 0;  // snapshots whose seq is stored
  std::uint64_t rows = 0;       // grain rows written
  std::vector<Row> pending;     // snapshots written, their per-snapshot entries not yet stored
  std::optional<std::uint64_t> last_snapshot_seq;
  std::uint64_t last_seq = 0;
  std::optional<FieldsLayout> fields_layout;  // unknown after a reopen: the next write recreates them
  // open while in SWMR mode
  Hid group;
  std::array<Hid, kColumns> columns;
  std::array<GrainState, kGrains> grains;
  GrainState radius;

  std::uint64_t snapshots() const { return committed + pending.size(); }
  void close_handles() {
    radius.set.close();
    for (auto& g : grains) g.set.close();
    for (auto& h : columns) h.close();
    group.close();
  }
};

bool same_silo(const proto::RunInfo& a, const proto::RunInfo& b, std::string& differs) {
  const auto cmp = [&](const char* name, double x, double y) {
    if (x != y && differs.empty())
      differs = std::string(name) + " " + std::to_string(y) + " recorded, " + std::to_string(x) + " now";
  };
  cmp("dim", a.dim, b.dim);
  cmp("d", a.d, b.d);
  cmp("aperture_radius", a.aperture_radius, b.aperture_radius);
  cmp("silo_radius", a.silo_radius, b.silo_radius);
  cmp("density", a.density, b.density);
  cmp("gravity", a.gravity, b.gravity);
  return differs.empty();
}

bool disk_full(int e) { return e == ENOSPC || e == EFBIG || e == EDQUOT; }

// What HDF5 said about a failure: " (disk full? File too large)",
// " (Input/output error)", " (addr overflow, ...)", or "".
std::string detail(const Hdf5Error& e) {
  const Cause& c = e.cause();
  if (c.errnum != 0) return std::string(" (") + (disk_full(c.errnum) ? "disk full? " : "") + c.text + ")";
  return c.text.empty() ? "" : " (" + c.text + ")";
}

// The cause of a failure for "write failed (...)": the system's error when
// there is one, else what failed.
std::string reason(const std::exception& e) {
  if (const auto* h = dynamic_cast<const Hdf5Error*>(&e)) {
    const Cause& c = h->cause();
    if (c.errnum != 0) return detail(*h).substr(1);
    return "(" + std::string(e.what()) + (c.text.empty() ? "" : ": " + c.text) + ")";
  }
  return std::string("(") + e.what() + ")";
}

}  // namespace

// ---------------------------------------------------------------------------

struct Recorder::Impl {
  std::string path;
  RecordingOptions opt;
  int fd = -1;  // holds the writer's lock
  Hid file;     // open in SWMR-write mode between calls
  std::vector<std::unique_ptr<RunState>> runs;
  std::string failed;  // the message of the failure that stopped the recording
  bool closed = false;
  int grain_rank = kGrainRank;  // of new per-grain datasets: 1 in a version 1 file taken over

  std::string prefix() const { return "recording " + path + ": "; }

  RunState* find(const std::string& run_id) {
    for (auto& r : runs)
      if (r->run_id == run_id) return r.get();
    return nullptr;
  }

  [[noreturn]] void fail(const std::string& what, const std::exception& e, const std::string& where) {
    if (const auto* busy = dynamic_cast<const Busy*>(&e)) throw std::runtime_error(busy->what());
    failed = prefix() + what + " " + reason(e) + (where.empty() ? "" : " " + where);
    throw std::runtime_error(failed);
  }

  void ensure_writable() const {
    if (!failed.empty()) throw std::runtime_error(failed);
    if (closed) throw std::runtime_error(prefix() + "the recording is closed");
  }

  // --- dataset access --------------------------------------------------------

  Hid grain_dapl(std::size_t element_bytes) const {
    Hid dapl = own(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose, "cannot make a dataset access property list");
    const std::size_t bytes = std::max<std::size_t>(std::size_t{1} << 20, 4 * opt.chunk * element_bytes);
    check(H5Pset_chunk_cache(dapl.get(), 521, bytes, 1.0), "cannot size the chunk cache");
    return dapl;
  }

  Hid open_dataset(hid_t group, const std::string& name, std::size_t element_bytes) const {
    const Hid dapl = grain_dapl(element_bytes);
    return own(H5Dopen2(group, name.c_str(), dapl.get()), H5Dclose, "cannot open dataset " + name);
  }

  void open_handles() {
    const Hid all = open_group(file.get(), "runs");
    for (auto& r : runs) {
      r->group = open_group(all.get(), r->link);
      if (!r->has_datasets) continue;
      for (std::size_t c = 0; c < kColumns; ++c) r->columns[c] = open_dataset(r->group.get(), kColumnSpecs[c].name, 8);
      for (std::size_t g = 0; g < kGrains; ++g) open_grains(*r, r->grains[g], kGrainSpecs[g].name);
      if (r->has_radius) open_grains(*r, r->radius, kRadiusSpec.name);
    }
  }

  void close_handles() {
    for (auto& r : runs) r->close_handles();
  }

  // Opens a per-grain dataset; the first time, its partial chunk is set up
  // (after a reopen: read back from the file) for `rows` rows.
  void open_grains(const RunState& r, GrainState& g, const char* name) {
    g.name = name;
    g.set = open_dataset(r.group.get(), name, 8);
    if (!g.chunk.empty()) return;
    const Hid stored = own(H5Dget_type(g.set.get()), H5Tclose, std::string("cannot read the type of ") + name);
    g.elem = H5Tget_size(stored.get());
    g.real = H5Tget_class(stored.get()) == H5T_FLOAT;
    g.memory_type = !g.real ? H5T_NATIVE_INT64 : g.elem == 4 ? H5T_NATIVE_FLOAT : H5T_NATIVE_DOUBLE;
    // the file's own chunk size and filters (it may have been made with other options)
    const Hid dcpl = own(H5Dget_create_plist(g.set.get()), H5Pclose, std::string("cannot read the layout of ") + name);
    std::array<hsize_t, 2> chunk{0, 0};
    const int rank = H5Pget_chunk(dcpl.get(), 2, chunk.data());
    if ((rank != 1 && rank != 2) || chunk[0] == 0)
      throw std::runtime_error(std::string("dataset ") + name + " of run " + r.run_id + " is not chunked");
    g.chunk_rows = chunk[0];
    const int filters = H5Pget_nfilters(dcpl.get());
    g.skip_filters = filters > 0 ? (1u << std::min(filters, 31)) - 1 : 0u;
    g.chunk.assign(g.chunk_rows * g.elem, std::byte{0});
    g.base = r.rows - r.rows % g.chunk_rows;
    g.filled = static_cast<std::size_t>(r.rows - g.base);
    g.dirty = false;
    if (g.filled == 0) return;
    const hsize_t n = g.filled;
    const Hid file_space = own(H5Dget_space(g.set.get()), H5Sclose, std::string("cannot read the shape of ") + name);
    check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, at(g.base).data(), nullptr, rows(n).data(), nullptr),
          std::string("cannot select in ") + name);
    const Hid memory_space = own(H5Screate_simple(1, &n, nullptr), H5Sclose, "cannot make a dataspace");
    check(H5Dread(g.set.get(), g.memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, g.chunk.data()),
          std::string("cannot read back the last chunk of ") + name);
  }

  // Appends n rows from `src` (elements of type `t`; nullptr: NaN) to a
  // per-grain dataset; full chunks go to the file.
  void append_rows(GrainState& g, const void* src, proto::DType t, std::uint64_t n, const std::string& what) {
    const auto* in = static_cast<const std::byte*>(src);
    const std::size_t in_elem = src ? proto::dtype_size(t) : 0;
    while (n > 0) {
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(n, g.chunk_rows - g.filled));
      std::byte* out = g.chunk.data() + g.filled * g.elem;
      if (!src) {
        for (std::size_t i = 0; i < take; ++i) {
          if (g.elem == 4) {
            const float v = std::numeric_limits<float>::quiet_NaN();
            std::memcpy(out + 4 * i, &v, 4);
          } else {
            const double v = std::numeric_limits<double>::quiet_NaN();
            std::memcpy(out + 8 * i, &v, 8);
          }
        }
      } else if (in_elem == g.elem) {
        std::memcpy(out, in, take * g.elem);  // same type (ids are i64 on both sides)
      } else if (g.elem == 8) {               // f32 into an f64 dataset
        for (std::size_t i = 0; i < take; ++i) {
          float f;
          std::memcpy(&f, in + 4 * i, 4);
          const double d = f;
          std::memcpy(out + 8 * i, &d, 8);
        }
      } else {  // f64 into an f32 dataset
        for (std::size_t i = 0; i < take; ++i) {
          double d;
          std::memcpy(&d, in + 8 * i, 8);
          const float f = static_cast<float>(d);
          std::memcpy(out + 4 * i, &f, 4);
        }
      }
      if (src) in += take * in_elem;
      g.filled += take;
      g.dirty = true;
      n -= take;
      if (g.filled == g.chunk_rows) {  // full: written once, through the filters
        const hsize_t count = g.chunk_rows;
        check(H5Dset_extent(g.set.get(), rows(g.base + count).data()), "cannot extend dataset " + what);
        const Hid file_space = own(H5Dget_space(g.set.get()), H5Sclose, "cannot read the shape of " + what);
        check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, at(g.base).data(), nullptr, rows(count).data(),
                                  nullptr),
              "cannot select in " + what);
        const Hid memory_space = own(H5Screate_simple(1, &count, nullptr), H5Sclose, "cannot make a dataspace");
        check(H5Dwrite(g.set.get(), g.memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, g.chunk.data()),
              "cannot write dataset " + what);
        g.base += g.chunk_rows;
        g.filled = 0;
        g.dirty = false;
        std::fill(g.chunk.begin(), g.chunk.end(), std::byte{0});
      }
    }
  }

  // Writes the partial chunk as it is (unfiltered, in place).
  void store_partial(const RunState& r, GrainState& g) {
    if (!g.dirty || g.filled == 0) return;
    const std::string what = r.link + "/" + g.name;
    check(H5Dset_extent(g.set.get(), rows(g.base + g.filled).data()), "cannot extend dataset " + what);
    check(H5Dwrite_chunk(g.set.get(), H5P_DEFAULT, g.skip_filters, at(g.base).data(), g.chunk.size(), g.chunk.data()),
          "cannot write dataset " + what);
    // HDF5 1.10 remembers the chunk with the wrong filter mask in the open
    // dataset: reads through it (a RecordingReader in this process shares it)
    // would try to decompress the raw chunk. A fresh handle reads the record.
    g.set.close();
    g.set = open_dataset(r.group.get(), g.name, g.elem);
    g.dirty = false;
  }

  // An unlinked, extendible, chunked dataset of `length` elements: 1-D (the per-snapshot
  // columns), or `length` x 1 with both dimensions unlimited (the per-grain datasets,
  // see kGrainRank).
  Hid create_extendible(hid_t f, hid_t file_type, hsize_t length, hsize_t chunk, bool filtered, const void* fill_double,
                        const std::uint64_t* fill_u64, const std::string& what, int rank = 1) const {
    const std::array<hsize_t, 2> unlimited{H5S_UNLIMITED, H5S_UNLIMITED};
    const Hid space = own(H5Screate_simple(rank, rows(length).data(), unlimited.data()), H5Sclose,
                          "cannot make the dataspace of " + what);
    const Hid dcpl = own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "cannot make a dataset creation property list");
    check(H5Pset_chunk(dcpl.get(), rank, rows(chunk).data()), "cannot set the chunk size of " + what);
    if (filtered && opt.compression > 0) {
      if (opt.shuffle) check(H5Pset_shuffle(dcpl.get()), "cannot set the shuffle filter of " + what);
      check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(opt.compression, 9))),
            "cannot set the deflate filter of " + what);
    }
    if (fill_double) check(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, fill_double), "cannot set the fill value");
    if (fill_u64) check(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_UINT64, fill_u64), "cannot set the fill value");
    const Hid dapl = grain_dapl(8);
    return own(H5Dcreate_anon(f, file_type, space.get(), dcpl.get(), dapl.get()), H5Dclose, "cannot create " + what);
  }

  // Appends n elements at `first` (the dataset grows to first + n).
  static void append(hid_t set, hsize_t first, hsize_t n, hid_t memory_type, const void* data,
                     const std::string& what) {
    const hsize_t size = first + n;
    check(H5Dset_extent(set, &size), "cannot extend dataset " + what);
    if (n == 0) return;
    const Hid file_space = own(H5Dget_space(set), H5Sclose, "cannot read the shape of " + what);
    check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &first, nullptr, &n, nullptr),
          "cannot select in " + what);
    const Hid memory_space = own(H5Screate_simple(1, &n, nullptr), H5Sclose, "cannot make a dataspace");
    check(H5Dwrite(set, memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, data),
          "cannot write dataset " + what);
  }

  // --- flushing --------------------------------------------------------------

  void sync() {
    if (opt.sync && ::fsync(fd) != 0) throw Hdf5Error("cannot fsync", Cause{errno, std::strerror(errno)});
  }

  template <class T> void store_column(RunState& r, Column c, T Row::*member) {
    std::vector<T> v;
    v.reserve(r.pending.size());
    for (const Row& row : r.pending) v.push_back(row.*member);
    append(r.columns[c].get(), r.committed, v.size(), H5Type<T>::memory(), v.data(),
           r.link + "/" + kColumnSpecs[c].name);
  }

  // Stores the pending per-snapshot entries: all but seq, flush, then seq, flush.
  void commit_pending() {
    for (auto& r : runs) {
      if (!r->has_datasets) continue;
      for (auto& g : r->grains) store_partial(*r, g);
      if (r->has_radius) store_partial(*r, r->radius);
    }
    bool any = false;
    for (auto& r : runs) {
      if (r->pending.empty()) continue;
      any = true;
      store_column(*r, kStep, &Row::step);
      store_column(*r, kTime, &Row::time);
      store_column(*r, kDischargeTime, &Row::discharge_time);
      store_column(*r, kCount, &Row::count);
      store_column(*r, kCrossed, &Row::crossed);
      store_column(*r, kCrossedMass, &Row::crossed_mass);
      store_column(*r, kOffset, &Row::offset);
    }
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush the file");
    sync();
    if (!any) return;
    for (auto& r : runs)
      if (!r->pending.empty()) store_column(*r, kSeq, &Row::seq);
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush the file");
    sync();
    for (auto& r : runs) {
      r->committed += r->pending.size();
      r->pending.clear();
    }
  }

  // Leaves SWMR mode to create objects with `build` (see the header comment).
  void restructure(const std::function<void(hid_t)>& build) {
    // The file must really close: another handle of it in this process (a
    // RecordingReader) would keep it open, still in SWMR-write mode.
    if (H5Fget_obj_count(file.get(), H5F_OBJ_FILE) > 1)
      throw Busy(prefix() +
                 "cannot create objects while the file is also open elsewhere in this process "
                 "(close its RecordingReader first)");
    commit_pending();
    close_handles();
    check(file.close(), "cannot close the file");
    const Hid fapl = writer_fapl(false);
    file = own(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, "cannot reopen the file for writing");
    build(file.get());
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush the file");
    check(H5Fstart_swmr_write(file.get()), "cannot start SWMR writing");
    open_handles();
  }

  // --- opening ---------------------------------------------------------------

  // One writer per file: a lock of the open file description (released when
  // the process dies), ignored where the system has no such locks.
  void lock() {
    struct flock lk {};
    lk.l_type = F_WRLCK;
    lk.l_whence = SEEK_SET;
    if (::fcntl(fd, F_OFD_SETLK, &lk) != 0 && errno != EINVAL)
      throw std::runtime_error("another Recorder is writing this file");
  }

  void open() {
    struct stat st {};
    const bool existed = ::stat(path.c_str(), &st) == 0;
    fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0)
      throw std::runtime_error(
          std::string(existed ? "cannot open the file for writing (" : "cannot create the file (") +
          std::strerror(errno) + ")");
    lock();
    if (::fstat(fd, &st) != 0)
      throw std::runtime_error(std::string("cannot stat the file (") + std::strerror(errno) + ")");
    if (st.st_size == 0)
      create();
    else
      resume(static_cast<std::uint64_t>(st.st_size));
  }

  // The new file is built under a temporary name and renamed over the empty
  // file at `path`, so a kill while creating leaves no half-made recording.
  void create() {
    try {
      common::replace_atomically(
          path,
          [&](const std::string& tmp) {
            const Hid fapl = writer_fapl(false);
            const Hid fcpl = paged_fcpl();
            Hid f =
                own(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose, "cannot create the file");
            write_attribute<std::int64_t>(f.get(), "siloflow_recording_version", kRecordingVersion);
            write_text_attribute(f.get(), "description",
                                 "siloflow collector recording; layout in docs/hdf5-layout.md; open with swmr=True");
            {
              // room for 80 runs: a header of about 3.9 kB, within a 4 kB page (128: 6 kB, two pages)
              const Hid gcpl = group_cpl(128, true, 80);
              const Hid runs_group = own(H5Gcreate2(f.get(), "runs", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose,
                                         "cannot create /runs");
            }
            check(f.close(), "cannot create the file");
          },
          ".creating");
    } catch (const std::system_error& e) {  // the flush or the rename
      throw Hdf5Error("cannot create the file", Cause{e.code().value(), std::strerror(e.code().value())});
    }
    // the lock moves to the new file
    const int locked = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    if (locked < 0) throw Hdf5Error("cannot open the file for writing", Cause{errno, std::strerror(errno)});
    ::close(std::exchange(fd, locked));
    lock();
    const Hid fapl = writer_fapl(false);
    file = own(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, "cannot open the file for writing");
    check(H5Fstart_swmr_write(file.get()), "cannot start SWMR writing");
  }

  void resume(std::uint64_t size) {
    if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error("not an HDF5 file (not overwriting it)");
    std::vector<RecordedRun> recorded;
    try {
      const RecordingReader reader(path);
      recorded = reader.runs();
      if (reader.version() < 2) grain_rank = 1;
    } catch (const std::runtime_error& e) { throw Named(e.what()); }
    // A killed writer may leave the file shorter than its end of allocation,
    // which a (non-SWMR) open for writing refuses: extend it with zeros.
    if (const haddr_t eoa = stored_eoa(path); eoa != HADDR_UNDEF && eoa > size)
      if (::ftruncate(fd, static_cast<off_t>(eoa)) != 0)
        throw std::runtime_error(std::string("cannot extend the file to its recorded size (") + std::strerror(errno) +
                                 ")");
    const Hid fapl = writer_fapl(true);
    file = own(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, "cannot open the file for writing");
    // A killed SWMR writer may have written metadata past the end of
    // allocation its superblock records: move that end to the end of the file
    // before anything is allocated (what h5clear --increment does).
    check(H5Fincrement_filesize(file.get(), 0), "cannot set the end of allocation");
    const Hid all = open_group(file.get(), "runs");
    for (const RecordedRun& rec : recorded) {
      auto r = std::make_unique<RunState>();
      r->run_id = rec.run_id;
      r->link = escape(rec.run_id);
      r->info = rec.info;
      r->committed = rec.snapshots;
      r->rows = rec.grains;
      r->last_snapshot_seq = rec.last_snapshot_seq;
      r->last_seq = rec.last_seq;
      r->ended = rec.ended;
      r->has_fields = rec.has_fields;
      const Hid g = open_group(all.get(), r->link);
      r->has_datasets = has_link(g.get(), "seq");
      r->has_radius = has_link(g.get(), kRadiusSpec.name);
      if (r->has_datasets) {
        // cut what a killed writer left past the recorded snapshots
        const auto cut = [&](const char* name, hsize_t length) {
          const Hid set = own(H5Dopen2(g.get(), name, H5P_DEFAULT), H5Dclose, std::string("cannot open ") + name);
          const Hid space = own(H5Dget_space(set.get()), H5Sclose, "cannot read a shape");
          std::array<hsize_t, 2> n{0, 1};  // rows (x 1 for per-grain datasets of version 2)
          if (H5Sget_simple_extent_ndims(space.get()) > 2)
            throw std::runtime_error(std::string("dataset ") + name + " has more than 2 dimensions");
          H5Sget_simple_extent_dims(space.get(), n.data(), nullptr);
          if (n[0] != length)
            check(H5Dset_extent(set.get(), rows(length).data()), std::string("cannot cut dataset ") + name);
        };
        for (const auto& c : kColumnSpecs) cut(c.name, r->committed);
        for (const auto& s : kGrainSpecs) cut(s.name, r->rows);
        if (r->has_radius) cut(kRadiusSpec.name, r->rows);
      }
      runs.push_back(std::move(r));
    }
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush the file");
    check(H5Fstart_swmr_write(file.get()), "cannot start SWMR writing");
    open_handles();
  }

  // --- building objects (in the non-SWMR phase) -------------------------------

  void build_run(hid_t f, const RunState& r, const std::string& json) {
    const Hid gcpl = group_cpl(32, false);
    const Hid g =
        own(H5Gcreate_anon(f, gcpl.get(), H5P_DEFAULT), H5Gclose, "cannot create the group of run " + r.run_id);
    const proto::RunInfo& i = r.info;
    write_text_attribute(g.get(), "run_id", r.run_id);
    write_text_attribute(g.get(), "source", i.source);
    write_text_attribute(g.get(), "code_version", i.code_version);
    write_attribute<std::int64_t>(g.get(), "dim", i.dim);
    write_attribute<double>(g.get(), "d", i.d);
    write_attribute<double>(g.get(), "aperture_radius", i.aperture_radius);
    write_attribute<double>(g.get(), "silo_radius", i.silo_radius);
    write_attribute<double>(g.get(), "density", i.density);
    write_attribute<double>(g.get(), "gravity", i.gravity);
    write_attribute<double>(g.get(), "dt", i.dt);
    write_attribute<std::int64_t>(g.get(), "snapshot_every", i.snapshot_every);
    write_attribute<double>(g.get(), "snapshot_interval", i.snapshot_interval);
    write_attribute<std::uint64_t>(g.get(), "seed", i.seed);
    write_attribute<std::int64_t>(g.get(), "particles", i.particles);
    write_attribute<std::uint64_t>(g.get(), "run_start_seq", r.run_start_seq);
    {
      const Hid set = create_text(f, json, json.size(), "dataset run_start");
      link(set.get(), g.get(), "run_start");
      const Hid toml = create_text(f, i.config_toml, i.config_toml.size(), "dataset config_toml");
      link(toml.get(), g.get(), "config_toml");
    }
    check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush the file");
    const Hid all = open_group(f, "runs");
    link(g.get(), all.get(), r.link);
  }

  // Grain chunk size: the option, or (0) the first snapshot's grain count, so that
  // every snapshot of a run with a steady count fills whole chunks and is
  // compressed at once (no partial chunk, no dead uncompressed copy).
  std::uint64_t grain_chunk(std::uint64_t first_count) const {
    if (opt.chunk > 0) return opt.chunk;
    return std::clamp<std::uint64_t>(first_count, 1024, std::uint64_t{1} << 20);
  }

  void build_datasets(hid_t f, const RunState& r, hid_t grain_type, hid_t radius_type, bool columns,
                      std::uint64_t chunk) {
    const Hid g = open_group(f, "runs/" + r.link);
    std::vector<std::pair<std::string, Hid>> made;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (columns) {
      for (const auto& c : kColumnSpecs) {
        const bool is_seq = std::string_view(c.name) == "seq";
        Hid set = create_extendible(f, c.file_type(), 0, opt.snapshot_chunk, false, nullptr,
                                    is_seq ? &kUncommittedSeq : nullptr, "dataset " + r.link + "/" + c.name);
        describe(set.get(), c.units, c.description);
        made.emplace_back(c.name, std::move(set));
      }
      for (std::size_t k = 0; k < kGrains; ++k) {
        const auto& s = kGrainSpecs[k];
        Hid set = create_extendible(f, k == kId ? H5T_STD_I64LE : grain_type, 0, chunk, true, nullptr, nullptr,
                                    "dataset " + r.link + "/" + s.name, grain_rank);
        describe(set.get(), s.units, s.description);
        made.emplace_back(s.name, std::move(set));
      }
    }
    if (radius_type >= 0) {
      Hid set = create_extendible(f, radius_type, r.rows, chunk, true, &nan, nullptr, "dataset " + r.link + "/radius",
                                  grain_rank);
      describe(set.get(), kRadiusSpec.units, kRadiusSpec.description);
      made.emplace_back(kRadiusSpec.name, std::move(set));
    }
    check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush the file");
    for (const auto& [name, set] : made) link(set.get(), g.get(), name);
  }

  void build_run_end(hid_t f, const RunState& r, const proto::MessageView& m, const proto::RunEnd& e) {
    const Hid g = open_group(f, "runs/" + r.link);
    const std::string json(m.body);
    const Hid set = create_text(f, json, json.size(), "dataset run_end");
    write_text_attribute(set.get(), "reason", e.reason);
    write_attribute<std::int64_t>(set.get(), "steps", e.steps);
    write_attribute<double>(set.get(), "time", e.time);
    write_attribute<std::int64_t>(set.get(), "snapshots", e.snapshots);
    write_attribute<std::int64_t>(set.get(), "crossed", e.crossed);
    write_attribute<double>(set.get(), "crossed_mass", e.crossed_mass);
    write_attribute<double>(set.get(), "discharge_time", e.discharge_time);
    write_attribute<std::uint64_t>(set.get(), "seq", m.seq);
    check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush the file");
    link(set.get(), g.get(), "run_end");
  }

  void build_fields(hid_t f, const RunState& r, const proto::Fields& v, const FieldsLayout& l) {
    const Hid g = open_group(f, "runs/" + r.link);
    const Hid gcpl = group_cpl(48, false);
    const Hid fg = own(H5Gcreate_anon(f, gcpl.get(), H5P_DEFAULT), H5Gclose, "cannot create the fields group");
    const auto add = [&](const char* name, Hid set, const char* units) {
      write_text_attribute(set.get(), "units", units);
      link(set.get(), fg.get(), name);
    };
    const std::int64_t dim = v.dim;
    add("dim", create_fixed(f, {}, H5T_STD_I64LE, H5T_NATIVE_INT64, &dim, "fields/dim"), "1");
    add("r", create_fixed(f, {l.nr}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.r.data(), "fields/r"), "m");
    add("z", create_fixed(f, {l.nz}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.z.data(), "fields/z"), "m");
    add("kernel", create_text(f, v.kernel, l.kernel_bytes, "fields/kernel"), "");
    for (const auto& [name, member, units] : kRealFields)
      add(name, create_fixed(f, {}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &(v.*member), name), units);
    for (const auto& [name, member, units] : kIntFields)
      add(name, create_fixed(f, {}, H5T_STD_I64LE, H5T_NATIVE_INT64, &(v.*member), name), units);
    for (const auto& [name, member] : kFlagFields) {
      const std::uint8_t flag = v.*member ? 1 : 0;
      add(name, create_fixed(f, {}, H5T_STD_U8LE, H5T_NATIVE_UINT8, &flag, name), "1");
    }
    for (const auto& [name, member, units] : kRealBins)
      if (!(v.*member).empty())
        add(name, create_fixed(f, {l.nz, l.nr}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, (v.*member).data(), name), units);
    for (const auto& [name, member] : kIntBins)
      if (!(v.*member).empty())
        add(name, create_fixed(f, {l.nz, l.nr}, H5T_STD_I64LE, H5T_NATIVE_INT64, (v.*member).data(), name), "1");
    check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush the file");
    link(fg.get(), g.get(), "fields");
  }

  // Rewrites stored fields of the same layout in place (allowed under SWMR).
  void rewrite_fields(const RunState& r, const proto::Fields& v, const FieldsLayout& l) {
    const Hid fg = open_group(r.group.get(), "fields");
    const auto put = [&](const char* name, hid_t memory_type, const void* data) {
      const Hid set = own(H5Dopen2(fg.get(), name, H5P_DEFAULT), H5Dclose, std::string("cannot open fields/") + name);
      check(H5Dwrite(set.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
            std::string("cannot write fields/") + name);
    };
    const std::int64_t dim = v.dim;
    put("dim", H5T_NATIVE_INT64, &dim);
    if (l.nr > 0) put("r", H5T_NATIVE_DOUBLE, v.r.data());
    if (l.nz > 0) put("z", H5T_NATIVE_DOUBLE, v.z.data());
    {
      const Hid type = string_type(l.kernel_bytes);
      const auto buf = padded(v.kernel, l.kernel_bytes);
      put("kernel", type.get(), buf.data());
    }
    for (const auto& [name, member, units] : kRealFields) put(name, H5T_NATIVE_DOUBLE, &(v.*member));
    for (const auto& [name, member, units] : kIntFields) put(name, H5T_NATIVE_INT64, &(v.*member));
    for (const auto& [name, member] : kFlagFields) {
      const std::uint8_t flag = v.*member ? 1 : 0;
      put(name, H5T_NATIVE_UINT8, &flag);
    }
    if (l.nr * l.nz == 0) return;
    for (const auto& [name, member, units] : kRealBins)
      if (!(v.*member).empty()) put(name, H5T_NATIVE_DOUBLE, (v.*member).data());
    for (const auto& [name, member] : kIntBins)
      if (!(v.*member).empty()) put(name, H5T_NATIVE_INT64, (v.*member).data());
  }

  // --- messages ----------------------------------------------------------------

  void on_run_start(const proto::MessageView& m) {
    proto::RunInfo info;
    try {
      info = proto::parse_run_info(m.body);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(prefix() + "run_start of run " + m.run_id + ": " + e.what());
    }
    if (!info.run_id.empty() && info.run_id != m.run_id)
      throw std::invalid_argument(prefix() + "run_start of run " + m.run_id + " names run " + info.run_id);
    info.run_id = m.run_id;
    if (RunState* r = find(m.run_id)) {  // a resumed run: continue it
      std::string differs;
      if (!same_silo(info, r->info, differs))
        throw std::invalid_argument(prefix() + "run_start of run " + m.run_id +
                                    " differs from the recorded one: " + differs);
      r->last_seq = std::max(r->last_seq, m.seq);
      return;
    }
    auto r = std::make_unique<RunState>();
    r->run_id = m.run_id;
    r->link = escape(m.run_id);
    r->info = info;
    r->run_start_seq = m.seq;
    r->last_seq = m.seq;
    RunState& run = *r;
    runs.push_back(std::move(r));
    try {
      restructure([&](hid_t f) { build_run(f, run, std::string(m.body)); });
    } catch (const std::exception& e) {
      runs.pop_back();
      fail("write failed", e, "creating run " + m.run_id);
    }
  }

  static hid_t file_type_of(const proto::ArrayView& a) {
    return a.dtype == proto::DType::f32 ? H5T_IEEE_F32LE : H5T_IEEE_F64LE;
  }

  void on_snapshot(const proto::MessageView& m) {
    const std::string where = prefix() + "snapshot seq " + std::to_string(m.seq) + " of run " + m.run_id;
    RunState* r = find(m.run_id);
    if (!r) throw std::invalid_argument(where + ": no run_start recorded for this run");
    proto::SnapshotLayout layout;
    try {
      layout = proto::snapshot_layout(m);
    } catch (const std::invalid_argument& e) { throw std::invalid_argument(where + ": " + e.what()); }
    const proto::SnapshotHeader& h = layout.header;
    const std::uint64_t n = h.count;
    std::array<const proto::ArrayView*, kGrains> arrays{layout.id};
    for (std::size_t k = kX; k < kGrains; ++k) arrays[k] = layout.real[k - kX];
    const proto::ArrayView* radius = layout.radius;
    if (m.seq == kUncommittedSeq) throw std::invalid_argument(where + ": seq 2^64-1 is reserved");
    if (r->last_snapshot_seq && m.seq <= *r->last_snapshot_seq) return;  // recorded already
    try {
      if (!r->has_datasets || (radius && !r->has_radius)) {
        const bool columns = !r->has_datasets;
        const hid_t radius_type = radius && !r->has_radius ? file_type_of(*radius) : -1;
        restructure([&](hid_t f) {
          build_datasets(f, *r, file_type_of(*arrays[kX]), radius_type, columns, grain_chunk(n));
          r->has_datasets = true;
          r->has_radius = r->has_radius || radius;
        });
      }
      for (std::size_t k = 0; k < kGrains; ++k)
        append_rows(r->grains[k], arrays[k]->data, arrays[k]->dtype, n, r->link + "/" + kGrainSpecs[k].name);
      if (r->has_radius)  // NaN rows for a snapshot sent without radii
        append_rows(r->radius, radius ? radius->data : nullptr, radius ? radius->dtype : proto::DType::f64, n,
                    r->link + "/radius");
    } catch (const std::invalid_argument&) { throw; } catch (const std::exception& e) {
      fail("write failed", e, "at snapshot seq " + std::to_string(m.seq) + " of run " + m.run_id);
    }
    r->pending.push_back({m.seq, h.step, h.time, h.discharge_time, n, h.crossed, h.crossed_mass, r->rows});
    r->rows += n;
    r->last_snapshot_seq = m.seq;
    r->last_seq = std::max(r->last_seq, m.seq);
  }

  void on_run_end(const proto::MessageView& m) {
    RunState* r = find(m.run_id);
    if (!r)
      throw std::invalid_argument(prefix() + "run_end of run " + m.run_id + ": no run_start recorded for this run");
    proto::RunEnd e;
    try {
      e = proto::parse_run_end(m.body);
    } catch (const std::invalid_argument& x) {
      throw std::invalid_argument(prefix() + "run_end of run " + m.run_id + ": " + x.what());
    }
    try {
      restructure([&](hid_t f) { build_run_end(f, *r, m, e); });
    } catch (const std::exception& x) { fail("write failed", x, "recording the run_end of run " + m.run_id); }
    r->ended = true;
    r->last_seq = std::max(r->last_seq, m.seq);
  }

  void on_fields(const proto::Fields& v) {
    RunState* r = find(v.run_id);
    const std::string where = prefix() + "fields of run " + v.run_id;
    if (!r) throw std::invalid_argument(where + ": no run_start recorded for this run");
    const std::size_t bins = v.r.size() * v.z.size();
    for (const auto& b : kRealBins)
      if (!(v.*b.member).empty() && (v.*b.member).size() != bins)
        throw std::invalid_argument(where + ": " + b.name + " has " + std::to_string((v.*b.member).size()) +
                                    " values, expected nz x nr = " + std::to_string(bins));
    for (const auto& b : kIntBins)
      if (!(v.*b.member).empty() && (v.*b.member).size() != bins)
        throw std::invalid_argument(where + ": " + b.name + " has " + std::to_string((v.*b.member).size()) +
                                    " values, expected nz x nr = " + std::to_string(bins));
    const FieldsLayout l = layout_of(v);
    try {
      if (r->fields_layout && fits(*r->fields_layout, l)) {
        FieldsLayout stored = *r->fields_layout;
        rewrite_fields(*r, v, stored);
      } else {
        restructure([&](hid_t f) { build_fields(f, *r, v, l); });
        r->fields_layout = l;
        r->has_fields = true;
      }
    } catch (const std::exception& e) { fail("write failed", e, "recording the fields of run " + v.run_id); }
  }

  // --- closing -----------------------------------------------------------------

  void release() {
    close_handles();
    file.close();
    if (fd >= 0) ::close(fd);  // drops the lock
    fd = -1;
    closed = true;
  }

  // After a failed write: the file is left as the failure left it (readable, as after a
  // SIGKILL: a write that fails part-way is a writer stopped part-way), and HDF5's state of
  // it is dropped without another byte reaching it: the file driver's descriptor is pointed
  // at /dev/null before the handles are closed, which flushes what HDF5 still holds. That
  // close can still fail (its last step truncates the file, which /dev/null refuses); HDF5
  // then keeps the file registered half destroyed and would crash closing it again at the
  // process's exit (SIGSEGV in H5F__close_cb): prepare_recording_process() keeps it from that.
  void abandon() {
    void* handle = nullptr;
    if (file && H5Fget_vfd_handle(file.get(), H5P_DEFAULT, &handle) >= 0 && handle) {
      const int null = ::open("/dev/null", O_RDWR | O_CLOEXEC);
      if (null >= 0) {
        ::dup2(null, *static_cast<int*>(handle));  // the sec2 driver's handle is its descriptor
        ::close(null);
      }
    }
    release();  // may fail (the close truncates, which /dev/null refuses): nothing to do about it
  }
};

// ---------------------------------------------------------------------------

void prepare_recording_process() {
  std::signal(SIGXFSZ, SIG_IGN);
  H5dont_atexit();  // fails, harmlessly, when HDF5 is in use already
}

Recorder::Recorder(std::string path, RecordingOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->path = std::move(path);
  impl_->opt = options;
  if (impl_->opt.snapshot_chunk == 0) throw std::invalid_argument(impl_->prefix() + "snapshot_chunk must be > 0");
  const QuietHdf5 quiet;
  try {
    impl_->open();
  } catch (const Named& e) {
    impl_->release();
    throw std::runtime_error(e.what());
  } catch (const Hdf5Error& e) {
    impl_->release();
    throw std::runtime_error(impl_->prefix() + e.what() + detail(e));
  } catch (const std::runtime_error& e) {
    impl_->release();
    throw std::runtime_error(impl_->prefix() + e.what());
  }
}

Recorder::~Recorder() {
  try {
    close();
  } catch (const std::exception& e) {  // a destructor cannot throw: say it at least
    std::fprintf(stderr, "siloflow: %s\n", e.what());
    const QuietHdf5 quiet;
    impl_->release();
  }
}

const std::string& Recorder::path() const { return impl_->path; }

void Recorder::do_write(const proto::MessageView& m) {
  const QuietHdf5 quiet;
  impl_->ensure_writable();
  switch (m.kind) {
    case proto::Kind::run_start: return impl_->on_run_start(m);
    case proto::Kind::snapshot: return impl_->on_snapshot(m);
    case proto::Kind::run_end: return impl_->on_run_end(m);
    default: return;  // heartbeats, acks, field traffic: not recorded
  }
}

void Recorder::write_fields(const proto::Fields& fields) {
  const QuietHdf5 quiet;
  impl_->ensure_writable();
  impl_->on_fields(fields);
}

void Recorder::flush() {
  const QuietHdf5 quiet;
  impl_->ensure_writable();
  try {
    impl_->commit_pending();
  } catch (const std::exception& e) {
    std::string where = "at flush()";
    for (const auto& r : impl_->runs)
      if (!r->pending.empty())
        where = "at flush(), with snapshots up to seq " + std::to_string(r->pending.back().seq) + " of run " +
                r->run_id + " pending";
    impl_->fail("write failed", e, where);
  }
}

void Recorder::close() {
  if (impl_->closed) return;
  const QuietHdf5 quiet;
  if (!impl_->failed.empty()) {
    impl_->abandon();
    return;
  }
  try {
    flush();
  } catch (...) {
    impl_->release();
    throw;
  }
  impl_->close_handles();
  const herr_t status = impl_->file.close();
  const Cause cause = hdf5_cause();
  impl_->release();
  if (status < 0) throw std::runtime_error(impl_->prefix() + "cannot close the file (" + cause.text + ")");
}

std::vector<RecordedRun> Recorder::runs() const {
  std::vector<RecordedRun> v;
  for (const auto& r : impl_->runs) {
    RecordedRun rec;
    rec.run_id = r->run_id;
    rec.info = r->info;
    rec.snapshots = r->snapshots();
    rec.grains = r->rows;
    rec.last_snapshot_seq = r->last_snapshot_seq;
    rec.last_seq = r->last_seq;
    rec.ended = r->ended;
    rec.has_fields = r->has_fields;
    v.push_back(std::move(rec));
  }
  return v;
}

}  // namespace siloflow::collector
