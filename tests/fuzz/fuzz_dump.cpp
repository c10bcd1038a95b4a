// libFuzzer target for the LAMMPS/LIGGGHTS dump reader and converter (import-dump,
// attach): the input is the text of a dump; every frame that reads is converted as
// import-dump converts it. A malformed dump must give an error ("file:line: ..."),
// never a crash, a hang, an out-of-bounds read or an allocation the input's size does
// not justify (build with -DSILOFLOW_FUZZ=ON using clang; docs/RELIABILITY.md "Fuzzing").
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "siloflow/collector/dump_import.hpp"

namespace {
class BytesLines final : public siloflow::collector::LineSource {
 public:
  BytesLines(const std::uint8_t* d, std::size_t n) : d_(reinterpret_cast<const char*>(d)), n_(n) {}
  bool line(std::string& out) override {
    if (at_ >= n_) return false;
    std::size_t end = at_;
    while (end < n_ && d_[end] != '\n') ++end;
    out.assign(d_ + at_, end - at_);
    at_ = end + 1;
    return true;
  }

 private:
  const char* d_;
  std::size_t n_, at_ = 0;
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace siloflow::collector;
  DumpImportOptions o;
  o.aperture_radius = 3e-3;
  o.silo_radius = 2e-2;
  DumpReader reader("fuzz.dump", std::make_unique<BytesLines>(data, size));
  DumpConverter conv(o);
  try {
    DumpFrame f;
    for (int frames = 0; frames < 64 && reader.next(f); ++frames) (void)conv.convert(std::move(f));
  } catch (const std::runtime_error&) {  // "fuzz.dump:LINE: ...": expected
  } catch (const std::invalid_argument&) {}
  return 0;
}
