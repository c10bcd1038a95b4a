#pragma once
// Private to the sim library: the HDF5 helpers of its state files and checkpoints
// (on top of common/hdf5.hpp). They throw std::runtime_error (common::hdf5::Hdf5Error)
// with messages that do not name the file; the public functions prefix the path (see
// `naming`).
#include <hdf5.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "siloflow/common/hdf5.hpp"
#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim::io::detail {

using namespace common::hdf5;  // Hid, own, check, QuietHdf5, H5Type, has_link, name_of, path_of, open_group,
                               // string_type

// Runs `body`, naming `path` in the message of any std::runtime_error from it.
template <class Body> auto naming(const std::string& path, Body&& body) {
  try {
    return body();
  } catch (const std::runtime_error& e) { throw std::runtime_error(path + ": " + e.what()); }
}

// Checksummed throughout, so that a damaged file is refused instead of read: the 1.10
// file format (superblock, object headers with their attributes, chunk indexes carry
// checksums) and every dataset with the Fletcher-32 filter (checked on every read).
inline Hid create_file(const std::string& path) {
  const Hid fapl = own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot make file access properties");
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V110, H5F_LIBVER_LATEST), "cannot set the file format");
  return own(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose,
             "cannot create the file " + path);
}

// Dataset creation properties: one chunk of the whole extent, Fletcher-32 checksum,
// no timestamps (the same content gives the same bytes). Empty extents: none needed.
inline Hid checksummed(const std::vector<hsize_t>& dims) {
  Hid dcpl = own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "cannot make dataset properties");
  check(H5Pset_obj_track_times(dcpl.get(), false), "cannot clear the timestamps");
  if (!dims.empty() && std::find(dims.begin(), dims.end(), hsize_t{0}) == dims.end()) {
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(dims.size()), dims.data()), "cannot set the chunk");
    check(H5Pset_fletcher32(dcpl.get()), "cannot set the checksum filter");
  }
  return dcpl;
}

inline void close_file(Hid& file, const std::string& path) {
  check(file.close(), "cannot close (flush) the file " + path);
}

inline Hid open_file(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("no such file");
  siloflow::common::hdf5::check_readable(path);  // a file this user may not read is not "not an HDF5 file"
  if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error("not an HDF5 file");
  return own(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "cannot open the file");
}

inline Hid create_group(hid_t loc, const char* name) {
  return own(H5Gcreate2(loc, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
             std::string("cannot create group /") + name);
}

inline void write_dataset(hid_t loc, const char* name, const std::vector<hsize_t>& dims, hid_t file_type,
                          hid_t memory_type, const void* data) {
  const Hid space = own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose,
                        "cannot make the dataspace of " + path_of(loc, name));
  const Hid set = own(H5Dcreate2(loc, name, file_type, space.get(), H5P_DEFAULT, checksummed(dims).get(), H5P_DEFAULT),
                      H5Dclose, "cannot create dataset " + path_of(loc, name));
  const bool empty = std::find(dims.begin(), dims.end(), hsize_t{0}) != dims.end();
  if (!empty)
    check(H5Dwrite(set.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
          "cannot write dataset " + path_of(loc, name));
}

template <class T, class A> void write_array(hid_t loc, const char* name, const std::vector<T, A>& v) {
  write_dataset(loc, name, {v.size()}, H5Type<T>::file(), H5Type<T>::memory(), v.data());
}

// Vectors as an array of shape dims x 3 (dims: the leading dimensions).
template <class A>
void write_vec3s(hid_t loc, const char* name, std::vector<hsize_t> dims, const std::vector<Vec3, A>& v) {
  std::vector<double> flat;
  flat.reserve(3 * v.size());
  for (const Vec3& a : v) flat.insert(flat.end(), {a.x, a.y, a.z});
  dims.push_back(3);
  write_dataset(loc, name, dims, H5Type<double>::file(), H5Type<double>::memory(), flat.data());
}

// A dataset of T (any stored width; integers only into integers) with its shape, into a
// vector with allocator A (the engine's Array, huge_pages.hpp, read in place).
template <class T, class A = std::allocator<T>>
std::vector<T, A> read_dataset(hid_t loc, const char* name, std::vector<hsize_t>& dims) {
  if (!has_link(loc, name)) throw std::runtime_error("missing dataset " + path_of(loc, name));
  const Hid set = own(H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose, "cannot open dataset " + path_of(loc, name));
  const Hid type = own(H5Dget_type(set.get()), H5Tclose, "cannot read the type of " + path_of(loc, name));
  const H5T_class_t cls = H5Tget_class(type.get());
  const bool numeric = cls == H5T_INTEGER || (cls == H5T_FLOAT && std::is_floating_point_v<T>);
  if (!numeric)
    throw std::runtime_error("dataset " + path_of(loc, name) + " holds " +
                             (cls == H5T_FLOAT ? "floating-point numbers, expected integers" : "no numbers"));
  const Hid space = own(H5Dget_space(set.get()), H5Sclose, "cannot read the shape of " + path_of(loc, name));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw std::runtime_error("cannot read the shape of " + path_of(loc, name));
  dims.assign(static_cast<std::size_t>(rank), 0);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  hsize_t count = 1;
  for (const hsize_t n : dims) count *= n;
  std::vector<T, A> v(count);
  if (count > 0)
    check(H5Dread(set.get(), H5Type<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()),
          "cannot read dataset " + path_of(loc, name));
  return v;
}

inline std::string shape_text(const std::vector<hsize_t>& dims) {
  std::string s = "(";
  for (std::size_t k = 0; k < dims.size(); ++k) s += (k ? ", " : "") + std::to_string(dims[k]);
  return s + ")";
}

// A 1-D dataset; `length` when given is the required number of values.
template <class T, class A = std::allocator<T>>
std::vector<T, A> read_array(hid_t loc, const char* name, std::optional<std::size_t> length = {}) {
  std::vector<hsize_t> dims;
  std::vector<T, A> v = read_dataset<T, A>(loc, name, dims);
  if (dims.size() != 1)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has shape " + shape_text(dims) + ", expected 1-D");
  if (length && v.size() != *length)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has " + std::to_string(v.size()) +
                             " values, expected " + std::to_string(*length));
  return v;
}
// The same into any vector (the engine's Array, huge_pages.hpp, included).
template <class T, class A>
void read_array_into(std::vector<T, A>& out, hid_t loc, const char* name, std::optional<std::size_t> length = {}) {
  out = read_array<T, A>(loc, name, length);
}

// An array of shape lead x 3, as vectors (into a vector with allocator A, as read_dataset).
template <class A = std::allocator<Vec3>>
std::vector<Vec3, A> read_vec3s(hid_t loc, const char* name, std::vector<hsize_t> lead) {
  std::vector<hsize_t> dims;
  const std::vector<double> flat = read_dataset<double>(loc, name, dims);
  lead.push_back(3);
  if (dims != lead)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has shape " + shape_text(dims) + ", expected " +
                             shape_text(lead));
  std::vector<Vec3, A> v(flat.size() / 3);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = Vec3{flat[3 * k], flat[3 * k + 1], flat[3 * k + 2]};
  return v;
}

template <class T> void write_attribute(hid_t loc, const char* name, T value) {
  const Hid space = own(H5Screate(H5S_SCALAR), H5Sclose, "cannot make the dataspace of " + attribute_what(loc, name));
  const Hid attr = own(H5Acreate2(loc, name, H5Type<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                       "cannot create " + attribute_what(loc, name));
  check(H5Awrite(attr.get(), H5Type<T>::memory(), &value), "cannot write " + attribute_what(loc, name));
}

inline void write_flag(hid_t loc, const char* name, bool value) {
  write_attribute<std::uint8_t>(loc, name, value ? 1 : 0);
}

template <class T> T read_attribute(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) throw std::runtime_error("missing " + attribute_what(loc, name));
  const Hid attr = own(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open " + attribute_what(loc, name));
  const Hid space = own(H5Aget_space(attr.get()), H5Sclose, "cannot read the shape of " + attribute_what(loc, name));
  if (H5Sget_simple_extent_npoints(space.get()) != 1)
    throw std::runtime_error(attribute_what(loc, name) + " is not a single value");
  T value{};
  check(H5Aread(attr.get(), H5Type<T>::memory(), &value), "cannot read " + attribute_what(loc, name));
  return value;
}

inline bool read_flag(hid_t loc, const char* name) { return read_attribute<std::uint8_t>(loc, name) != 0; }

// A text as a one-element string dataset (no size limit, unlike attributes).
inline void write_text(hid_t loc, const char* name, const std::string& text) {
  const Hid type = string_type(text.size());
  const std::vector<hsize_t> one{1};  // one element, not scalar: a scalar cannot be chunked (checksummed)
  const Hid space =
      own(H5Screate_simple(1, one.data(), nullptr), H5Sclose, "cannot make the dataspace of " + path_of(loc, name));
  const Hid set = own(H5Dcreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, checksummed(one).get(), H5P_DEFAULT),
                      H5Dclose, "cannot create dataset " + path_of(loc, name));
  std::vector<char> buf(std::max<std::size_t>(1, text.size()), '\0');
  std::copy(text.begin(), text.end(), buf.begin());
  check(H5Dwrite(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
        "cannot write dataset " + path_of(loc, name));
}

inline std::string read_text(hid_t loc, const char* name) {
  if (!has_link(loc, name)) throw std::runtime_error("missing dataset " + path_of(loc, name));
  const Hid set = own(H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose, "cannot open dataset " + path_of(loc, name));
  const Hid stored = own(H5Dget_type(set.get()), H5Tclose, "cannot read the type of " + path_of(loc, name));
  if (H5Tget_class(stored.get()) != H5T_STRING || H5Tis_variable_str(stored.get()) != 0)
    throw std::runtime_error("dataset " + path_of(loc, name) + " is not a fixed-length string");
  const std::size_t size = H5Tget_size(stored.get());
  const Hid type = string_type(size);
  std::vector<char> buf(size, '\0');
  check(H5Dread(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
        "cannot read dataset " + path_of(loc, name));
  return std::string(buf.data(), std::find(buf.begin(), buf.end(), '\0') - buf.begin());
}

}  // namespace siloflow::sim::io::detail
