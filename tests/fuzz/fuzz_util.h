// Helpers shared by the libFuzzer targets: a failed check prints what it found and aborts (so
// libFuzzer records the input as a crash), and parsers that only read files get the bytes through
// a private temporary folder.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace fuzz {

[[noreturn]] inline void Fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz check failed: %s: %s\n", what, detail.c_str());
  std::abort();
}

#define FUZZ_CHECK(cond, detail)              \
  do {                                        \
    if (!(cond)) ::fuzz::Fail(#cond, detail); \
  } while (0)

// A folder of this process under the system temp dir, made once, removed at exit.
inline const std::filesystem::path& Dir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path d = std::filesystem::temp_directory_path() /
                              ("gbcam-fuzz-" + std::to_string(static_cast<long>(::getpid())));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(Dir(), ec);
    });
    return d;
  }();
  return dir;
}

// Writes `bytes` to Dir()/name and returns its path.
inline std::string WriteTemp(const std::string& name, std::string_view bytes) {
  const std::filesystem::path p = Dir() / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p.string();
}

}  // namespace fuzz
