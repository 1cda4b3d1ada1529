// Progress lines on a terminal, stage timing, output folders: what the commands share.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "gbuf/base/status.h"

namespace app {

// Stage lines on stderr ("[gbcam] rendering G-buffer ... 0.12 s") when it is a terminal or when
// forced; silent otherwise so scripts read clean stdout.
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled) {}
  static Progress ForTerminal() { return Progress(::isatty(2) != 0); }
  void Stage(const std::string& what) {
    if (enabled_) std::fprintf(stderr, "[gbcam] %s ...", what.c_str());
  }
  void Done(double seconds) {
    if (enabled_) std::fprintf(stderr, " %.2f s\n", seconds);
  }
  bool enabled() const { return enabled_; }

 private:
  bool enabled_;
};

class Stopwatch {
 public:
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

// Runs one stage: progress line, timing entry in `out.timings`.
template <class Out, class F>
auto Timed(Out& out, Progress& pr, const std::string& key, const std::string& what, F&& f) {
  pr.Stage(what);
  Stopwatch sw;
  auto r = f();
  const double s = sw.Seconds();
  pr.Done(s);
  out.timings.emplace_back(key, s);
  return r;
}

// Creates the output folder (and its parents), or says why it cannot.
inline gbuf::Status EnsureDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    return {gbuf::ErrorCode::kFileWrite, "cannot create the output folder: " + ec.message(), {dir}};
  return {};
}

struct Outputs {
  std::vector<std::pair<std::string, std::string>> files;  // role -> path, in the order written
  void Add(const std::string& role, const std::string& path) { files.emplace_back(role, path); }
};

}  // namespace app
