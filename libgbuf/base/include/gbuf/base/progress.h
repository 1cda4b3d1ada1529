// Progress and cancellation of long work (issue 26): the library reports through this small
// interface between its units of work (operations, stages, tiles, program lines) and checks
// Cancelled() there; app/ prints it (a bar on a terminal, plain lines otherwise, nothing with
// --quiet). The library never prints.
//
// Contract: Step() starts a named step, Advance() says how far it is (`done` of `total` units,
// e.g. 3 of 12 tiles), EndStep() ends it after `seconds`; Detail() is extra text a --verbose
// reader wants. A step a library function starts it ends, also on error. Cancelled() may turn
// true at any time (a signal handler sets the flag); work that sees it stops at its next unit
// boundary and returns ErrorCode::kCancelled, having finished and kept the units before.
// Threads: Step/Advance/EndStep/Detail from the thread that runs the work; Cancelled() and
// the cancel flag from any thread or a signal handler (a lock-free atomic).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

namespace gbuf {

class Progress {
 public:
  virtual ~Progress() = default;
  virtual void Step(const std::string& what) { (void)what; }
  virtual void Advance(int64_t done, int64_t total, const char* unit) { (void)done, (void)total, (void)unit; }
  virtual void EndStep(double seconds) { (void)seconds; }
  virtual void Detail(const std::string& text) { (void)text; }

  // The flag a signal handler sets (not owned; may be null: never cancelled).
  void SetCancelFlag(const std::atomic<bool>* flag) { cancel_ = flag; }
  bool Cancelled() const { return cancel_ && cancel_->load(std::memory_order_relaxed); }

 private:
  const std::atomic<bool>* cancel_ = nullptr;
};

// A Progress that reports nothing and is never cancelled: the default of every API taking one.
inline Progress& NoProgress() {
  static Progress p;
  return p;
}

}  // namespace gbuf
