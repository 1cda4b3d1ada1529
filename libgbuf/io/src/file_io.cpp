#include "gbuf/file_io.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace gbuf {

namespace {

// Fixed storage the signal handler can read without allocating: slots of temporary paths
// (state 0 free, 1 being written, 2 registered) and a buffer of finished paths.
constexpr int kSlots = 64;
constexpr size_t kPathMax = 4096;
struct Slot {
  std::atomic<int> state{0};
  char path[kPathMax];
};
Slot gSlots[kSlots];
constexpr size_t kFinishedMax = 16384;
char gFinished[kFinishedMax];
std::atomic<size_t> gFinishedLen{0};
std::atomic<bool> gFinishedTruncated{false};
const char* gProgram = "gbcam";

void Register(const std::string& tmp) {
  if (tmp.size() >= kPathMax) return;  // not tracked: the rename or the writer's own cleanup handles it
  for (Slot& s : gSlots) {
    int expect = 0;
    if (s.state.compare_exchange_strong(expect, 1)) {
      std::memcpy(s.path, tmp.c_str(), tmp.size() + 1);
      s.state.store(2);
      return;
    }
  }
}

void Unregister(const std::string& tmp) {
  for (Slot& s : gSlots) {
    int expect = 2;
    if (s.state.load() == 2 && tmp == s.path && s.state.compare_exchange_strong(expect, 1)) {
      s.state.store(0);
      return;
    }
  }
}

void RecordFinished(const std::string& path) {
  static std::atomic<bool> lock{false};
  while (lock.exchange(true)) {
  }
  const size_t len = gFinishedLen.load();
  const size_t need = path.size() + (len ? 2 : 0);
  if (len + need < kFinishedMax) {
    if (len) std::memcpy(gFinished + len, ", ", 2);
    std::memcpy(gFinished + len + (len ? 2 : 0), path.data(), path.size());
    gFinishedLen.store(len + need);
  } else {
    gFinishedTruncated.store(true);
  }
  lock.store(false);
}

void Put(const char* s) {
  size_t n = 0;
  while (s[n]) ++n;
  while (n > 0) {
    const ssize_t w = ::write(2, s, n);
    if (w <= 0) return;
    s += w;
    n -= static_cast<size_t>(w);
  }
}

// Cooperative Ctrl-C (SetCooperativeInterrupt): the first SIGINT sets this flag and returns, so
// the work stops at its next unit boundary; a second one ends the process at once.
std::atomic<std::atomic<bool>*> gCooperative{nullptr};

void EndInterrupted(int sig);

extern "C" void OnInterrupt(int sig) {
  std::atomic<bool>* flag = gCooperative.load();
  if (sig == SIGINT && flag && !flag->load()) {
    flag->store(true);
    Put(gProgram);
    Put(": stopping at the next tile, move or operation boundary (Ctrl-C again to stop now)\n");
    return;
  }
  EndInterrupted(sig);
}

void EndInterrupted(int sig) {
  int removed = 0;
  for (Slot& s : gSlots)
    if (s.state.load() == 2 && ::unlink(s.path) == 0) ++removed;
  Put(gProgram);
  Put(sig == SIGINT ? ": interrupted by SIGINT" : sig == SIGTERM ? ": interrupted by SIGTERM" : ": interrupted by SIGHUP");
  Put(removed > 0 ? "; removed the partial output" : "");
  Put(removed > 1 ? "s" : "");
  const size_t len = gFinishedLen.load();
  if (len == 0) {
    Put("; no output finished\n");
  } else {
    Put("; finished: ");
    ssize_t w = ::write(2, gFinished, len);
    (void)w;
    Put(gFinishedTruncated.load() ? ", ...\n" : "\n");
  }
  // End with the signal itself, so the parent sees how the process ended.
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

}  // namespace

void SetCooperativeInterrupt(std::atomic<bool>* flag) { gCooperative.store(flag); }

void EndAfterCooperativeInterrupt() {
  gCooperative.store(nullptr);
  EndInterrupted(SIGINT);  // outside the handler SIGINT is not blocked: the raise ends the process
  ::_exit(128 + SIGINT);
}

void InstallInterruptCleanup(const char* program) {
  gProgram = program;
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = OnInterrupt;
  sigemptyset(&sa.sa_mask);
  sigaddset(&sa.sa_mask, SIGINT);
  sigaddset(&sa.sa_mask, SIGTERM);
  sigaddset(&sa.sa_mask, SIGHUP);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(sig, &sa, nullptr);
}

int PendingTempFiles() {
  int n = 0;
  for (const Slot& s : gSlots) n += s.state.load() == 2;
  return n;
}

void DiscardTempFile(const std::string& tmpPath) {
  std::remove(tmpPath.c_str());
  Unregister(tmpPath);
}

Expected<std::string> ReadFileBytes(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    return Status(ErrorCode::kFileOpen, "not a regular file (a folder?)", SourceLoc{path});
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(ErrorCode::kFileOpen, std::string("cannot open: ") + std::strerror(errno),
                         SourceLoc{path});
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad())
    return Status(ErrorCode::kFileRead, "read failed", SourceLoc{path});
  return ss.str();
}

std::string TempPathFor(const std::string& path) {
  // Keep the extension last: writers such as OpenImageIO choose the format from it.
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  const std::string tag = ".tmp-" + std::to_string(static_cast<long>(::getpid()));
  std::string tmp;
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash) || dot == slash + 1)
    tmp = path + tag;
  else
    tmp = path.substr(0, dot) + tag + path.substr(dot);
  Register(tmp);
  return tmp;
}

Status CommitTempFile(const std::string& tmpPath, const std::string& path) {
  if (std::rename(tmpPath.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    DiscardTempFile(tmpPath);
    return {ErrorCode::kFileWrite, "cannot rename temporary file into place: " + why,
            SourceLoc{path}};
  }
  Unregister(tmpPath);
  RecordFinished(path);
  return {};
}

Status WriteFileAtomic(const std::string& path, std::string_view bytes) {
  const std::string tmp = TempPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      const std::string why = std::strerror(errno);
      DiscardTempFile(tmp);
      return {ErrorCode::kFileWrite, "cannot create: " + why, SourceLoc{path}};
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      DiscardTempFile(tmp);
      return {ErrorCode::kFileWrite, "write failed (disk full?)", SourceLoc{path}};
    }
  }
  return CommitTempFile(tmp, path);
}

}  // namespace gbuf
