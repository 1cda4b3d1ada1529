// Progress lines on a terminal, stage timing, output folders: what the commands share.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "gbuf/base/progress.h"
#include "gbuf/base/status.h"
#include "gbuf/file_io.h"

namespace app {

// How much a command says on stderr and whether stdout is JSON: set once by main from --quiet,
// --verbose and --json (issue 26).
enum class Verbosity { kQuiet, kNormal, kVerbose };
struct OutputSettings {
  Verbosity verbosity = Verbosity::kNormal;
  bool json = false;
};
inline OutputSettings& Settings() {
  static OutputSettings s;
  return s;
}

// The flag the first Ctrl-C sets while work that checks it runs (CooperativeInterrupt below).
inline std::atomic<bool>& CancelFlag() {
  static std::atomic<bool> f{false};
  return f;
}

// Progress of long work on stderr (the library reports through gbuf::Progress): on a terminal a
// bar rewritten in place with the step's units done, their rate and an ETA; otherwise plain lines
// for the steps that last more than a second (their progress at most every 5 s once a second has
// passed, their end); nothing with --quiet. --verbose adds
// the details the library reports (each stage's seconds). Stage/Done are the older names of
// Step/EndStep.
class Progress : public gbuf::Progress {
 public:
  enum class Mode { kSilent, kLines, kBar };
  explicit Progress(bool enabled) : mode_(!enabled || Settings().verbosity == Verbosity::kQuiet ? Mode::kSilent
                                          : ::isatty(2) != 0                                   ? Mode::kBar
                                                                                               : Mode::kLines) {
    SetCancelFlag(&CancelFlag());
  }
  static Progress ForTerminal() { return Progress(true); }
  void Stage(const std::string& what) { Step(what); }
  void Done(double seconds) { EndStep(seconds); }
  bool enabled() const { return mode_ != Mode::kSilent; }
  Mode mode() const { return mode_; }

  // Steps nest (a CSG mesh made inside an operation): the inner one's end restores the outer.
  void Step(const std::string& what) override {
    const auto now = Clock::now();
    steps_.push_back({what, now, now - std::chrono::seconds(5)});
    // Plain lines are for steps longer than a second (a log of a script's run stays short): the
    // first says so once a second has passed, from Advance or the step's end.
    if (mode_ == Mode::kBar) std::fprintf(stderr, "\r\033[K[gbcam] %s ...", what.c_str());
    std::fflush(stderr);
  }
  void Advance(int64_t done, int64_t total, const char* unit) override {
    if (mode_ == Mode::kSilent || total <= 0 || steps_.empty()) return;
    Open& st = steps_.back();
    const auto now = Clock::now();
    // A bar redraws at most 10 times a second; plain lines come every 5 s (the end says the rest).
    if (mode_ == Mode::kBar ? now - st.lastDraw < std::chrono::milliseconds(100) && done < total
                            : now - st.t0 < std::chrono::seconds(1) || now - st.lastDraw < std::chrono::seconds(5) || done >= total)
      return;
    st.lastDraw = now;
    const double s = std::chrono::duration<double>(now - st.t0).count();
    const double rate = s > 0 ? static_cast<double>(done) / s : 0;
    const double eta = rate > 0 ? static_cast<double>(total - done) / rate : 0;
    char tail[160];
    std::snprintf(tail, sizeof tail, "%lld/%lld %s, %.2f %s/s, ETA %.0f s", static_cast<long long>(done),
                  static_cast<long long>(total), unit, rate, unit, eta);
    if (mode_ == Mode::kBar) {
      constexpr int kWidth = 24;
      const int fill = static_cast<int>(kWidth * static_cast<double>(done) / static_cast<double>(total));
      std::string bar(static_cast<size_t>(std::clamp(fill, 0, kWidth)), '#');
      bar.resize(kWidth, '.');
      std::fprintf(stderr, "\r\033[K[gbcam] %s [%s] %s", st.what.c_str(), bar.c_str(), tail);
    } else {
      std::fprintf(stderr, "[gbcam]   %s: %s\n", st.what.c_str(), tail);
    }
    std::fflush(stderr);
  }
  void EndStep(double seconds) override {
    if (steps_.empty()) return;
    const std::string what = steps_.back().what;
    steps_.pop_back();
    if (mode_ == Mode::kBar) std::fprintf(stderr, "\r\033[K[gbcam] %s ... %.2f s\n", what.c_str(), seconds);
    if (mode_ == Mode::kLines && seconds >= 1) std::fprintf(stderr, "[gbcam] %s: done in %.2f s\n", what.c_str(), seconds);
    if (mode_ == Mode::kBar && !steps_.empty()) std::fprintf(stderr, "[gbcam] %s ...", steps_.back().what.c_str());
    std::fflush(stderr);
  }
  void Detail(const std::string& text) override {
    if (mode_ == Mode::kSilent || Settings().verbosity != Verbosity::kVerbose) return;
    if (mode_ == Mode::kBar)
      std::fprintf(stderr, "\r\033[K[gbcam]   %s\n[gbcam] %s ...", text.c_str(), steps_.empty() ? "" : steps_.back().what.c_str());
    else
      std::fprintf(stderr, "[gbcam]   %s\n", text.c_str());
    std::fflush(stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  struct Open {
    std::string what;
    Clock::time_point t0, lastDraw;
  };
  Mode mode_;
  std::vector<Open> steps_;
};

// While alive, the first Ctrl-C only sets CancelFlag() (the work stops at its next boundary and
// returns ErrorCode::kCancelled); a second one ends the process at once (gbuf/file_io.h).
class CooperativeInterrupt {
 public:
  CooperativeInterrupt() { gbuf::SetCooperativeInterrupt(&CancelFlag()); }
  ~CooperativeInterrupt() { gbuf::SetCooperativeInterrupt(nullptr); }
  CooperativeInterrupt(const CooperativeInterrupt&) = delete;
  CooperativeInterrupt& operator=(const CooperativeInterrupt&) = delete;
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
