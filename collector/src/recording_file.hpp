#pragma once
// The HDF5 building blocks of a recording that survives SIGKILL (recorder.cpp
// says how the whole works): file access and creation properties (latest format,
// no HDF5 locks, paged file space so a metadata block never straddles a page),
// groups sized so that adding a link is one in-place write, datasets written
// whole at creation and linked in afterwards, attributes, and the stored end of
// allocation a killed writer leaves. Internal to the collector (recorder.cpp).
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <string>
#include <vector>

#include "siloflow/common/hdf5.hpp"

namespace siloflow::collector::recording_file {

using namespace common::hdf5;

// check() and own() with the message made only on failure, after the cause is taken
// (a later HDF5 call clears it). Messages here name objects with H5Iget_name, which for an
// object not linked yet (a recording builds its objects unlinked, then links them) searches
// the whole file for a path to it: made eagerly, every new run or fields group cost a walk
// over all the runs already recorded (2,000 runs: more than a minute at a collector's exit).
template <class What> void check_or(herr_t status, const What& what) {
  if (status >= 0) return;
  Cause cause = hdf5_cause();
  throw Hdf5Error(what(), std::move(cause));
}
template <class What> Hid own_or(hid_t id, Hid::Close close, const What& what) {
  if (id < 0) {
    Cause cause = hdf5_cause();
    throw Hdf5Error(what(), std::move(cause));
  }
  return Hid(id, close);
}

inline std::vector<char> padded(const std::string& text, std::size_t size) {
  std::vector<char> buf(std::max<std::size_t>(1, size), '\0');
  std::copy(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(std::min(size, text.size())), buf.begin());
  return buf;
}

template <class T> void write_attribute(hid_t loc, const char* name, T value) {
  const auto what = [&](const char* verb) { return [=] { return verb + attribute_what(loc, name); }; };
  const Hid space = own_or(H5Screate(H5S_SCALAR), H5Sclose, what("cannot make the dataspace of "));
  const Hid attr = own_or(H5Acreate2(loc, name, H5Type<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                          what("cannot create "));
  check_or(H5Awrite(attr.get(), H5Type<T>::memory(), &value), what("cannot write "));
}

// A variable-length UTF-8 string attribute (h5py reads it as str).
inline void write_text_attribute(hid_t loc, const char* name, const std::string& text) {
  const auto what = [&](const char* verb) { return [=] { return verb + attribute_what(loc, name); }; };
  const Hid type = variable_string_type(H5T_CSET_UTF8);
  const Hid space = own_or(H5Screate(H5S_SCALAR), H5Sclose, what("cannot make the dataspace of "));
  const Hid attr = own_or(H5Acreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                          what("cannot create "));
  const char* data = text.c_str();
  check_or(H5Awrite(attr.get(), type.get(), &data), what("cannot write "));
}

inline void describe(hid_t loc, const char* units, const char* description) {
  write_text_attribute(loc, "units", units);
  write_text_attribute(loc, "description", description);
}

// Dataset creation properties for a dataset rewritten in place under SWMR:
// contiguous, its storage allocated at creation (no layout change later).
inline Hid fixed_dcpl() {
  Hid dcpl = own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "cannot make a dataset creation property list");
  check(H5Pset_alloc_time(dcpl.get(), H5D_ALLOC_TIME_EARLY), "cannot set the allocation time");
  return dcpl;
}

// An unlinked dataset of `dims` (empty: scalar), written whole with `data`.
inline Hid create_fixed(hid_t file, const std::vector<hsize_t>& dims, hid_t file_type, hid_t memory_type,
                        const void* data, const std::string& what) {
  const Hid space = dims.empty() ? own(H5Screate(H5S_SCALAR), H5Sclose, "cannot make the dataspace of " + what)
                                 : own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose,
                                       "cannot make the dataspace of " + what);
  const Hid dcpl = fixed_dcpl();
  Hid set =
      own(H5Dcreate_anon(file, file_type, space.get(), dcpl.get(), H5P_DEFAULT), H5Dclose, "cannot create " + what);
  hsize_t n = 1;
  for (const hsize_t d : dims) n *= d;
  if (n > 0) check(H5Dwrite(set.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "cannot write " + what);
  return set;
}

inline Hid create_text(hid_t file, const std::string& text, std::size_t size, const std::string& what) {
  const Hid type = string_type(size);
  const auto buf = padded(text, size);
  return create_fixed(file, {}, type.get(), type.get(), buf.data(), what);
}

// Links an unlinked object into `parent` as `name`, replacing a link of that name.
inline void link(hid_t object, hid_t parent, const std::string& name) {
  if (has_link(parent, name))
    check_or(H5Ldelete(parent, name.c_str(), H5P_DEFAULT), [&] { return "cannot unlink " + path_of(parent, name); });
  const Hid lcpl = own(H5Pcreate(H5P_LINK_CREATE), H5Pclose, "cannot make a link creation property list");
  check(H5Pset_char_encoding(lcpl.get(), H5T_CSET_UTF8), "cannot set the link encoding");
  check_or(H5Olink(object, parent, name.c_str(), lcpl.get(), H5P_DEFAULT),
           [&] { return "cannot link " + name + " into " + name_of(parent); });
}

// Group creation properties: links (and attributes) stored in the group's own
// object header, sized up front for `estimate` links (default: `links`, the
// most kept there), so adding a link is one in-place write. That write is
// SIGKILL-safe only if the header fits in one file space page (paged_fcpl()).
inline Hid group_cpl(unsigned links, bool track_order, unsigned estimate = 0) {
  Hid gcpl = own(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "cannot make a group creation property list");
  check(H5Pset_link_phase_change(gcpl.get(), std::max(links, 8u), std::max(links, 8u) * 3 / 4),
        "cannot set the link storage");
  check(H5Pset_est_link_info(gcpl.get(), estimate ? estimate : links, 24), "cannot set the link estimate");
  check(H5Pset_attr_phase_change(gcpl.get(), 64, 48), "cannot set the attribute storage");
  if (track_order)
    check(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "cannot track the link creation order");
  return gcpl;
}

// File access: latest format (SWMR needs it), no HDF5 file locks; on a reopen,
// the status flags of a killed writer cleared. (The close degree stays the
// default, which a RecordingReader in the same process must match.)
inline Hid writer_fapl(bool clear_status_flags) {
  Hid fapl = own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot make a file access property list");
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST), "cannot select the latest format");
  check(H5Pset_file_locking(fapl.get(), 0, 1), "cannot turn off file locking");
  if (clear_status_flags) {
    hbool_t yes = 1;
    check(H5Pset(fapl.get(), "clear_status_flags", &yes), "cannot set clear_status_flags");
  }
  return fapl;
}

// File creation: paged file space (HDF5's "paged aggregation") with pages of
// the system's page size, so that no metadata block smaller than a page
// straddles a page boundary. A write() that a SIGKILL interrupts stops at a
// page boundary of the page cache (Linux copies page by page and checks for a
// fatal signal in between): a block that straddles one can reach the file half
// new, half old, and then fails its checksum for ever (SWMR's write ordering
// cannot help a writer that is dead). Within a page, the write is all or nothing.
inline std::size_t page_bytes() {
  const long page = ::sysconf(_SC_PAGESIZE);
  return static_cast<std::size_t>(std::max(4096L, page));
}

inline Hid paged_fcpl() {
  Hid fcpl = own(H5Pcreate(H5P_FILE_CREATE), H5Pclose, "cannot make a file creation property list");
  check(H5Pset_file_space_strategy(fcpl.get(), H5F_FSPACE_STRATEGY_PAGE, 0, 1), "cannot select paged file space");
  check(H5Pset_file_space_page_size(fcpl.get(), page_bytes()), "cannot set the file space page size");
  return fcpl;
}

// The end of allocation recorded in the file (0 when it cannot be read).
inline haddr_t stored_eoa(const std::string& path) {
  Hid fapl = own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot make a file access property list");
  check(H5Pset_file_locking(fapl.get(), 0, 1), "cannot turn off file locking");
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
  if (id < 0) {
    hbool_t yes = 1;
    H5Pset(fapl.get(), "clear_status_flags", &yes);
    H5Pset(fapl.get(), "skip_eof_check", &yes);
    id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
  }
  if (id < 0) return 0;
  const Hid file(id, H5Fclose);
  haddr_t eoa = 0;
  if (H5Fget_eoa(file.get(), &eoa) < 0) return 0;
  return eoa;
}

}  // namespace siloflow::collector::recording_file
