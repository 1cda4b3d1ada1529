// Reading a TOML file with errors that name the file, line and column (toml++; included only by
// the translation units that read TOML: job_file.cpp, machine_file.cpp, tool_library.cpp).
#pragma once

#include <toml++/toml.h>

#include <cmath>
#include <optional>
#include <string>

#include "gbuf/base/status.h"
#include "gbuf/file_io.h"

namespace jobs {

// Where a TOML node was read (file:line:col).
inline gbuf::SourceLoc TomlLoc(const std::string& path, const toml::node& n) {
  return gbuf::SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

// A finite number at `n` into `out`, else an error naming `key` and where it is.
inline gbuf::Status TomlNumber(const std::string& path, const toml::node& n, const std::string& key, double& out) {
  const std::optional<double> v = n.value<double>();
  if (!v || !std::isfinite(*v)) return {gbuf::ErrorCode::kInvalidArgument, "'" + key + "' must be a number", TomlLoc(path, n)};
  out = *v;
  return {};
}

inline gbuf::Expected<toml::table> ParseTomlText(const std::string& text, const std::string& path) {
  try {
    return toml::parse(text, std::string_view(path));
  } catch (const toml::parse_error& e) {
    return gbuf::Status(gbuf::ErrorCode::kSyntax, std::string(e.description()),
                        gbuf::SourceLoc{path, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)});
  }
}

inline gbuf::Expected<toml::table> ReadTomlFile(const std::string& path) {
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return bytes.status();
  try {
    return toml::parse(*bytes, std::string_view(path));
  } catch (const toml::parse_error& e) {
    return gbuf::Status(gbuf::ErrorCode::kSyntax, std::string(e.description()),
                        gbuf::SourceLoc{path, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)});
  }
}

}  // namespace jobs
