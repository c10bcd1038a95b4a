// HDF5 C-API helpers shared by the sim's state files and checkpoints
// (sim/src/state_io.cpp) and the collector's recording (recorder.cpp,
// recording_reader.cpp): owned identifiers, checked calls, quiet error stacks,
// the stored and in-memory type of each value type.
//
// Failures throw Hdf5Error, a std::runtime_error whose message does not name the
// file and which carries the cause HDF5 recorded (the errno of a failed system
// call), captured at once: any later HDF5 call clears the error stack.
#pragma once

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace siloflow::common::hdf5 {

// Throws "cannot read it (errno text)" for a file this user cannot open for reading (HDF5's
// own check then says "not an HDF5 file" of a checkpoint the user may not read).
inline void check_readable(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // (a pipe: no wait for a writer)
  if (fd < 0) throw std::runtime_error(std::string("cannot read it (") + std::strerror(errno) + ")");
  ::close(fd);
}

struct Cause {
  int errnum = 0;    // errno of the failed system call, 0 if none was recorded
  std::string text;  // its strerror text, or HDF5's innermost description
};

inline herr_t walk_error(unsigned, const H5E_error2_t* e, void* data) {
  auto* cause = static_cast<Cause*>(data);
  if (!e->desc) return 0;
  const std::string_view desc = e->desc;
  if (const auto at = desc.find("errno = "); at != std::string_view::npos) {
    cause->errnum = std::atoi(std::string(desc.substr(at + 8, 6)).c_str());
    cause->text = std::strerror(cause->errnum);
  } else if (cause->errnum == 0) {
    cause->text = desc;  // walking downward: the innermost description is the last
  }
  return 0;
}

inline Cause hdf5_cause() {
  Cause c;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, walk_error, &c);
  return c;
}

class Hdf5Error : public std::runtime_error {
 public:
  Hdf5Error(const std::string& what, Cause cause) : std::runtime_error(what), cause_(std::move(cause)) {}
  const Cause& cause() const { return cause_; }

 private:
  Cause cause_;
};

// An HDF5 identifier, closed with `close` when it goes.
class Hid {
 public:
  using Close = herr_t (*)(hid_t);
  Hid() = default;
  Hid(hid_t id, Close close) : id_(id), close_(close) {}
  Hid(Hid&& o) noexcept : id_(std::exchange(o.id_, -1)), close_(o.close_) {}
  Hid& operator=(Hid&& o) noexcept {
    if (this != &o) {
      close();
      id_ = std::exchange(o.id_, -1);
      close_ = o.close_;
    }
    return *this;
  }
  ~Hid() { close(); }
  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }
  herr_t close() { return id_ >= 0 ? close_(std::exchange(id_, -1)) : 0; }

 private:
  hid_t id_ = -1;
  Close close_ = nullptr;
};

inline Hid own(hid_t id, Hid::Close close, const std::string& what) {
  if (id < 0) throw Hdf5Error(what, hdf5_cause());
  return Hid(id, close);
}

inline void check(herr_t status, const std::string& what) {
  if (status < 0) throw Hdf5Error(what, hdf5_cause());
}

// HDF5's automatic error printing off for its lifetime.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// The stored (file) and in-memory HDF5 types of T.
template <class T> struct H5Type;
template <> struct H5Type<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t memory() { return H5T_NATIVE_DOUBLE; }
};
template <> struct H5Type<std::int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t memory() { return H5T_NATIVE_INT64; }
};
template <> struct H5Type<std::uint64_t> {
  static hid_t file() { return H5T_STD_U64LE; }
  static hid_t memory() { return H5T_NATIVE_UINT64; }
};
template <> struct H5Type<std::int32_t> {
  static hid_t file() { return H5T_STD_I32LE; }
  static hid_t memory() { return H5T_NATIVE_INT32; }
};
template <> struct H5Type<std::uint32_t> {
  static hid_t file() { return H5T_STD_U32LE; }
  static hid_t memory() { return H5T_NATIVE_UINT32; }
};
template <> struct H5Type<std::uint8_t> {
  static hid_t file() { return H5T_STD_U8LE; }
  static hid_t memory() { return H5T_NATIVE_UINT8; }
};

inline bool has_link(hid_t loc, const std::string& name) { return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0; }

inline std::string name_of(hid_t loc) {
  char buf[512] = "";
  H5Iget_name(loc, buf, sizeof buf);
  return buf[0] ? buf : "/";
}

// "/walls/xi": the path of `name` under `loc`, for messages.
inline std::string path_of(hid_t loc, const std::string& name) {
  const std::string base = name_of(loc);
  return base + (base == "/" ? "" : "/") + name;
}

// An existing group or dataset; "missing group /a/b" when there is no such link.
inline Hid open_group(hid_t loc, const std::string& name) {
  if (!has_link(loc, name)) throw std::runtime_error("missing group " + path_of(loc, name));
  return own(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), H5Gclose, "cannot open group " + path_of(loc, name));
}
inline Hid open_dataset(hid_t loc, const std::string& name) {
  if (!has_link(loc, name)) throw std::runtime_error("missing dataset " + path_of(loc, name));
  return own(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open dataset " + path_of(loc, name));
}

// "attribute NAME of /path/of/loc", for messages.
inline std::string attribute_what(hid_t loc, const char* name) {
  return std::string("attribute ") + name + " of " + name_of(loc);
}

// A fixed-length (null-padded, UTF-8) string type of `size` bytes.
inline Hid string_type(std::size_t size) {
  Hid type = own(H5Tcopy(H5T_C_S1), H5Tclose, "cannot make a string type");
  check(H5Tset_size(type.get(), std::max<std::size_t>(1, size)), "cannot size a string type");
  check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "cannot make a string type");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "cannot make a string type");
  return type;
}

// A variable-length string type in `cset`.
inline Hid variable_string_type(H5T_cset_t cset) {
  Hid type = own(H5Tcopy(H5T_C_S1), H5Tclose, "cannot make a string type");
  check(H5Tset_size(type.get(), H5T_VARIABLE), "cannot make a string type");
  check(H5Tset_cset(type.get(), cset), "cannot make a string type");
  return type;
}

}  // namespace siloflow::common::hdf5
