// File I/O unit: whole-file reads and atomic writes (temporary file in the same folder, then
// rename), so an interrupted or failed write never leaves a truncated output behind.
#pragma once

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

// Renames a finished temporary file over `path`; removes the temporary on failure.
Status CommitTempFile(const std::string& tmpPath, const std::string& path);

}  // namespace gbuf
