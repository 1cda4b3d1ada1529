// File I/O unit: whole-file reads and atomic writes (temporary file in the same folder, then
// rename), so an interrupted or failed write never leaves a truncated output behind.
//
// Interrupts: a temporary file is registered from TempPathFor until CommitTempFile (or
// DiscardTempFile) settles it, and every committed path is recorded. After
// InstallInterruptCleanup, SIGINT, SIGTERM and SIGHUP remove the registered temporaries, print
// one line on stderr naming the signal and the outputs that finished, and end the process with
// the signal (exit status 128 + signal number to a shell). The handler uses only
// async-signal-safe calls (unlink, write) on fixed buffers filled before the signal.
// Threads: TempPathFor, CommitTempFile and DiscardTempFile may be called from any thread.
#pragma once

#include <atomic>
#include <string>
#include <string_view>

#include "gbuf/base/status.h"

namespace gbuf {

Expected<std::string> ReadFileBytes(const std::string& path);

// Writes `bytes` to `path` atomically; creates no folders.
Status WriteFileAtomic(const std::string& path, std::string_view bytes);

// The temporary name WriteFileAtomic uses for `path`: "out/a.png" -> "out/a.tmp-PID.png"
// (the extension stays last, for writers that pick the format from it, e.g. images).
std::string TempPathFor(const std::string& path);

// Renames a finished temporary file over `path`; removes the temporary on failure. Either way
// the temporary is no longer registered; on success `path` is recorded as finished.
Status CommitTempFile(const std::string& tmpPath, const std::string& path);

// Removes a temporary file that will not be committed (a writer failed) and unregisters it.
void DiscardTempFile(const std::string& tmpPath);

// Installs the SIGINT/SIGTERM/SIGHUP handler described above; `program` starts its message
// ("gbcam: interrupted by SIGTERM; finished: out/a.ngc, out/report.json"). Call once, early.
void InstallInterruptCleanup(const char* program);

// Cooperative Ctrl-C for work that checks a cancel flag between its units (gbuf/base/progress.h):
// while `flag` is set here, the first SIGINT only sets *flag (and says so on stderr), so the work
// stops at its next boundary with ErrorCode::kCancelled; a second SIGINT, SIGTERM and SIGHUP act
// as above at once. nullptr turns it off. The flag must outlive its registration.
void SetCooperativeInterrupt(std::atomic<bool>* flag);

// After work stopped for a cooperative SIGINT: the handler's own ending (temporaries removed,
// the finished outputs named, the process ended by SIGINT). Does not return.
[[noreturn]] void EndAfterCooperativeInterrupt();

// The temporaries registered now (for tests).
int PendingTempFiles();

}  // namespace gbuf
