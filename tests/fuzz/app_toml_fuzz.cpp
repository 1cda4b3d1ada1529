// libFuzzer target for the TOML files jobs read: jobs (first byte % 3 == 0), machine profiles (1) and
// tool libraries (2). They are read from paths, so the bytes go through a file in the fuzzer's
// own folder, next to a valid tool library (lib.toml: samples/tools/library.toml) and machine
// (mill.toml: samples/machines/router-600.toml) that the seed jobs name. Any bytes must give a value or a Status naming the file and a line — no crash, no hang,
// no sanitizer report, no exception escaping (toml++ parse errors included).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "jobs/job.h"
#include "jobs/machine_file.h"
#include "jobs/tool_library.h"

namespace {

void WriteCompanions() {
  static const bool done = [] {
    std::filesystem::copy_file(GBCAM_SAMPLES "/tools/library.toml", fuzz::Dir() / "lib.toml",
                               std::filesystem::copy_options::overwrite_existing);
    std::filesystem::copy_file(GBCAM_SAMPLES "/machines/router-600.toml", fuzz::Dir() / "mill.toml",
                               std::filesystem::copy_options::overwrite_existing);
    return true;
  }();
  (void)done;
}

template <typename T>
void CheckStatus(const gbuf::Expected<T>& r, bool needFile) {
  if (r.ok()) return;
  FUZZ_CHECK(!r.status().message().empty(), "an error says what is wrong");
  if (needFile) FUZZ_CHECK(!r.status().loc().file.empty(), "an error names the file: " + r.status().ToString());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  WriteCompanions();
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0: CheckStatus(jobs::LoadJob(fuzz::WriteTemp("job.toml", text), ""), false); break;
    case 1: CheckStatus(jobs::LoadMachine(fuzz::WriteTemp("machine.toml", text)), true); break;
    default: CheckStatus(jobs::LoadToolLibrary(fuzz::WriteTemp("tools.toml", text)), true); break;
  }
  return 0;
}
