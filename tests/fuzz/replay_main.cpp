// A main() for a libFuzzer target in the normal (g++) build: it feeds every file of the folders
// it is given — the target's seed corpus and the inputs that once failed — to
// LLVMFuzzerTestOneInput once, in name order, and prints how many it ran. The target's own checks
// abort on a failed round trip, so ctest sees a crash as a failure. This is how every target's
// corpus runs in CI's main suite, beside the ASan + UBSan lane's fresh fuzzing of the parsers
// (scripts/sanitize.sh): the job-file and scene targets need the runner and the renderer, whose
// sanitized builds CI's 30 minutes cannot hold, but their corpora replay here at no build cost.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int main(int argc, char** argv) {
  std::vector<std::filesystem::path> files;
  for (int a = 1; a < argc; ++a) {
    std::error_code ec;
    if (!std::filesystem::is_directory(argv[a], ec)) {
      std::fprintf(stderr, "replay: %s is not a folder\n", argv[a]);
      return 2;
    }
    for (const auto& e : std::filesystem::directory_iterator(argv[a]))
      if (e.is_regular_file()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr, "replay: no input in the folders given\n");
    return 2;
  }
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.good() && !in.eof()) {
      std::fprintf(stderr, "replay: cannot read %s\n", f.c_str());
      return 2;
    }
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  }
  std::printf("replay: %zu inputs, each once, no check failed\n", files.size());
  return 0;
}
