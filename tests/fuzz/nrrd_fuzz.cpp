// libFuzzer target for the NRRD volume reader (.nrrd attached raw/gzip, .nhdr with a detached
// data file). The reader takes a path, so the bytes go through a file in the fuzzer's own
// folder: first byte even -> f.nrrd; odd -> f.nhdr with the same bytes also in d.raw (a
// `data file: d.raw` line then finds them). Any bytes must give a volume or a Status naming
// the file — no crash, no hang, no sanitizer report. The round trip is asserted: a volume that
// loads is written (raw, then gzip) and read back bit for bit.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "gbuf/volume.h"
#include "gbuf/volume_io.h"

namespace {

void CheckSame(const gbuf::Volume& a, const gbuf::Volume& b) {
  FUZZ_CHECK(a.nx == b.nx && a.ny == b.ny && a.nz == b.nz, "dimensions survive");
  FUZZ_CHECK(a.origin == b.origin && a.spacing == b.spacing, "origin and spacing survive");
  FUZZ_CHECK(a.values.size() == b.values.size() &&
                 std::memcmp(a.values.data(), b.values.data(), a.values.size() * sizeof(float)) == 0,
             "samples survive bit for bit");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  const bool detached = data[0] & 1;
  if (detached) fuzz::WriteTemp("d.raw", bytes);
  const std::string path = fuzz::WriteTemp(detached ? "f.nhdr" : "f.nrrd", bytes);
  auto r = gbuf::ReadNrrd(path);
  if (!r.ok()) {
    FUZZ_CHECK(!r.status().loc().file.empty(), "an error names the file: " + r.status().ToString());
    return 0;
  }
  FUZZ_CHECK(gbuf::ValidLattice(*r), "a volume that loads has nx*ny*nz samples");
  for (bool gz : {false, true}) {
    const std::string out = (fuzz::Dir() / (gz ? "w.gz.nrrd" : "w.nrrd")).string();
    const gbuf::Status st = gbuf::WriteNrrd(*r, out, gz);
    FUZZ_CHECK(st.ok(), st.ToString());
    auto back = gbuf::ReadNrrd(out);
    FUZZ_CHECK(back.ok(), back.ok() ? "" : back.status().ToString());
    CheckSame(*r, *back);
  }
  return 0;
}
