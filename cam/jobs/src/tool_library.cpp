// toml++ for tool libraries (machine_file.cpp holds the other use).
#include "jobs/tool_library.h"

#include "toml_file.h"

#include <cmath>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

namespace {

SourceLoc At(const std::string& path, const toml::node& n) {
  return SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

}  // namespace

gbuf::Expected<ToolLibrary> LoadToolLibrary(const std::string& path) {
  auto parsed = ReadTomlFile(path);
  if (!parsed) return parsed.status();
  const toml::table& t = *parsed;
  ToolLibrary lib;
  lib.path = path;
  for (auto&& [k, v] : t)
    if (k.str() != "tool")
      return Status(ErrorCode::kInvalidArgument, "unknown key '" + std::string(k.str()) + "' (a library holds [[tool]] tables)", At(path, v));
  const toml::array* tools = t["tool"].as_array();
  if (!tools || tools->empty())
    return Status(ErrorCode::kInvalidArgument, "no [[tool]] table", SourceLoc{path, 1, 1});
  for (const toml::node& node : *tools) {
    const toml::table* tt = node.as_table();
    if (!tt) return Status(ErrorCode::kInvalidArgument, "'tool' must be a table ([[tool]])", At(path, node));
    std::optional<int64_t> number;
    std::string name, kind, spec;
    std::map<std::string, double> num;  // numeric keys by name
    for (auto&& [k, v] : *tt) {
      const std::string key(k.str());
      if (key == "number") {
        number = v.value<int64_t>();
        if (!number || *number < 0 || *number > 99999)
          return Status(ErrorCode::kInvalidArgument, "'number' must be an integer tool number 0..99999", At(path, v));
      } else if (key == "name" || key == "kind" || key == "spec") {
        const std::optional<std::string> s = v.value<std::string>();
        if (!s || s->empty()) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a non-empty string", At(path, v));
        (key == "name" ? name : key == "kind" ? kind : spec) = *s;
      } else if (key == "diameter" || key == "corner_radius" || key == "angle" || key == "tip_diameter" ||
                 key == "flutes" || key == "flute_length" || key == "shank_diameter" || key == "reach" ||
                 key == "holder_diameter") {
        const std::optional<double> d = v.value<double>();
        if (!d || !std::isfinite(*d)) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a number", At(path, v));
        num[key] = *d;
      } else {
        return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [[tool]]", At(path, v));
      }
    }
    const SourceLoc here = At(path, node);
    if (!number) return Status(ErrorCode::kInvalidArgument, "[[tool]] without 'number'", here);
    const bool shapeKeys = !kind.empty() || num.count("diameter") || num.count("corner_radius") ||
                           num.count("angle") || num.count("tip_diameter");
    if (!spec.empty() && shapeKeys)
      return Status(ErrorCode::kInvalidArgument, "give either 'spec' or the shape keys (kind, diameter, ...), not both", here);
    if (spec.empty()) {
      // The full form, written as the command-line spec so one parser checks both.
      if (kind.empty() || !num.count("diameter"))
        return Status(ErrorCode::kInvalidArgument, "[[tool]] needs 'kind' and 'diameter' (or 'spec')", here);
      auto f = [&](const char* key) { return gbuf::FormatFixed(num.at(key), 9); };
      spec = kind + ":" + f("diameter");
      if (kind == "bull") {
        if (!num.count("corner_radius")) return Status(ErrorCode::kInvalidArgument, "a bull tool needs 'corner_radius'", here);
        spec += ":" + f("corner_radius");
      } else if (kind == "vee" || kind == "taperball") {
        if (!num.count("angle")) return Status(ErrorCode::kInvalidArgument, "a " + kind + " tool needs 'angle'", here);
        spec += ":" + f("angle");
        if (num.count("tip_diameter")) spec += ":" + f("tip_diameter");
      }
    }
    static const std::pair<const char*, const char*> kExtras[] = {
        {"flutes", "flutes"}, {"flute_length", "flute"}, {"shank_diameter", "shank"}, {"reach", "reach"},
        {"holder_diameter", "holder"}};
    for (const auto& [key, short_] : kExtras)
      if (num.count(key)) spec += std::string(",") + short_ + "=" + gbuf::FormatFixed(num.at(key), 9);
    auto c = cam::ParseToolSpec(spec);
    if (!c) return Status(c.status().code(), c.status().message(), here);
    const int n = static_cast<int>(*number);
    if (lib.byNumber.count(n)) return Status(ErrorCode::kInvalidArgument, "tool number " + std::to_string(n) + " given twice", here);
    lib.byNumber[n] = *c;
    if (!name.empty()) {
      if (lib.numberOfName.count(name)) return Status(ErrorCode::kInvalidArgument, "tool name '" + name + "' given twice", here);
      lib.numberOfName[name] = n;
    }
  }
  return lib;
}

gbuf::Expected<cam::Cutter> ResolveTool(const std::string& spec, const ToolLibrary* library) {
  if (library) {
    if (auto it = library->numberOfName.find(spec); it != library->numberOfName.end())
      return library->byNumber.at(it->second);
    if (spec.size() > 1 && (spec[0] == 'T' || spec[0] == 't') &&
        spec.find_first_not_of("0123456789", 1) == std::string::npos) {
      const int n = std::stoi(spec.substr(1));
      if (auto it = library->byNumber.find(n); it != library->byNumber.end()) return it->second;
      return Status(ErrorCode::kInvalidArgument, "tool " + spec + " is not in " + library->path);
    }
  }
  if (library && spec.find(':') == std::string::npos) {
    std::string names;
    for (const auto& [n, num] : library->numberOfName) names += (names.empty() ? "" : ", ") + n;
    return Status(ErrorCode::kInvalidArgument, "tool '" + spec + "' is neither a name in " + library->path +
                                                   " (" + names + "), a T number, nor a tool spec");
  }
  return cam::ParseToolSpec(spec);
}

}  // namespace jobs
