#include "gbuf/file_io.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace gbuf {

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
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash) || dot == slash + 1)
    return path + tag;
  return path.substr(0, dot) + tag + path.substr(dot);
}

Status CommitTempFile(const std::string& tmpPath, const std::string& path) {
  if (std::rename(tmpPath.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmpPath.c_str());
    return {ErrorCode::kFileWrite, "cannot rename temporary file into place: " + why,
            SourceLoc{path}};
  }
  return {};
}

Status WriteFileAtomic(const std::string& path, std::string_view bytes) {
  const std::string tmp = TempPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      return {ErrorCode::kFileWrite, std::string("cannot create: ") + std::strerror(errno),
              SourceLoc{path}};
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      return {ErrorCode::kFileWrite, "write failed (disk full?)", SourceLoc{path}};
    }
  }
  return CommitTempFile(tmp, path);
}

}  // namespace gbuf
