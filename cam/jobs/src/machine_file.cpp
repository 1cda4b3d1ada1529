// The only translation unit that includes toml++ for machine files.
#include "jobs/machine_file.h"

#include "toml_file.h"

#include <filesystem>

#include "gbuf/file_io.h"
#include "jobs/job.h"
#include "postproc/dialect.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

namespace {

SourceLoc At(const std::string& path, const toml::node& n) {
  return SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

Status Number(const std::string& path, const toml::node& n, const std::string& key, double& out) {
  return TomlNumber(path, n, key, out);
}

}  // namespace

gbuf::Expected<postproc::Machine> LoadMachine(const std::string& nameOrPath) {
  if (const postproc::Machine* m = postproc::FindMachine(nameOrPath)) return *m;
  std::error_code ec;
  if (!std::filesystem::exists(nameOrPath, ec)) {
    std::string names;
    for (const auto& n : postproc::MachineNames()) names += (names.empty() ? "" : ", ") + n;
    return Status(ErrorCode::kInvalidArgument,
                  "'" + nameOrPath + "' is neither a built-in machine (" + names + ") nor a machine file");
  }
  const std::string& path = nameOrPath;
  auto parsed = ReadTomlFile(path);
  if (!parsed) return parsed.status();
  const toml::table& t = *parsed;
  postproc::Machine m;
  m.name = std::filesystem::path(path).stem().string();
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    if (key == "name" || key == "description" || key == "dialect") {
      const std::optional<std::string> s = v.value<std::string>();
      if (!s) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a string", At(path, v));
      if (key == "name") m.name = *s;
      if (key == "description") m.description = *s;
      if (key == "dialect") {
        if (!postproc::FindDialect(*s))
          return Status(ErrorCode::kInvalidArgument, "unknown dialect '" + *s + "' (" + postproc::DialectList() + ")", At(path, v));
        m.dialect = *s;
      }
    } else if (key == "max_feed_mm_per_min") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.maxFeedMmPerMin));
    } else if (key == "rapid_mm_per_min") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.rapidMmPerMin));
    } else if (key == "max_rpm") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.maxRpm));
    } else if (key == "min_rpm") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.minRpm));
    } else if (key == "accel_mm_per_s2") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.accelMmPerS2));
    } else if (key == "accel_z_mm_per_s2") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.accelZMmPerS2));
      if (!(m.accelZMmPerS2 > 0)) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be > 0", At(path, v));
    } else if (key == "junction_deviation_mm") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.junctionDeviationMm));
      if (!(m.junctionDeviationMm >= 0)) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be >= 0", At(path, v));
    } else if (key == "arc_tolerance_mm") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.arcToleranceMm));
      if (!(m.arcToleranceMm > 0)) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be > 0", At(path, v));
    } else if (key == "tool_change_s") {
      GBUF_RETURN_IF_ERROR(Number(path, v, key, m.toolChangeS));
      if (!(m.toolChangeS >= 0)) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be >= 0", At(path, v));
    } else if (key == "lookahead_blocks") {
      const std::optional<int64_t> n = v.value<int64_t>();
      if (!n || *n < 1 || *n > 10000)
        return Status(ErrorCode::kInvalidArgument, "'lookahead_blocks' must be a whole number in [1, 10000]", At(path, v));
      m.lookaheadBlocks = static_cast<int>(*n);
    } else if (key == "arcs" || key == "canned_cycles" || key == "mist_coolant") {
      const std::optional<bool> b = v.value<bool>();
      if (!b) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be true or false", At(path, v));
      (key == "arcs" ? m.arcs : key == "canned_cycles" ? m.cannedCycles : m.mistCoolant) = *b;
    } else if (key == "travel") {
      const toml::table* tr = v.as_table();
      if (!tr) return Status(ErrorCode::kInvalidArgument, "'travel' must be a table of x, y, z ranges", At(path, v));
      for (auto&& [ak, av] : *tr) {
        const std::string axis(ak.str());
        const int a = axis == "x" ? 0 : axis == "y" ? 1 : axis == "z" ? 2 : -1;
        const toml::array* r = av.as_array();
        if (a < 0) return Status(ErrorCode::kInvalidArgument, "unknown key 'travel." + axis + "' (x, y, z)", At(path, av));
        if (!r || r->size() != 2)
          return Status(ErrorCode::kInvalidArgument, "'travel." + axis + "' must be [min, max] in mm", At(path, av));
        GBUF_RETURN_IF_ERROR(Number(path, *r->get(0), "travel." + axis, m.minMm[a]));
        GBUF_RETURN_IF_ERROR(Number(path, *r->get(1), "travel." + axis, m.maxMm[a]));
        if (!(m.minMm[a] < m.maxMm[a]))
          return Status(ErrorCode::kInvalidArgument, "'travel." + axis + "' needs min < max", At(path, av));
      }
    } else if (key == "work_offsets") {
      // [work_offsets] G54 = [x, y, z]: each zero's machine position (mm), as the shop measured it.
      const toml::table* wo = v.as_table();
      if (!wo) return Status(ErrorCode::kInvalidArgument, "'work_offsets' must be a table of G54 .. G59 = [x, y, z]", At(path, v));
      for (auto&& [ok, ov] : *wo) {
        const std::string name(ok.str());
        const int w = ParseWorkOffset(name);
        const toml::array* r = ov.as_array();
        if (w == 0) return Status(ErrorCode::kInvalidArgument, "unknown key 'work_offsets." + name + "' (G54 .. G59)", At(path, ov));
        if (!r || r->size() != 3)
          return Status(ErrorCode::kInvalidArgument, "'work_offsets." + name + "' must be [x, y, z] in mm", At(path, ov));
        for (int a = 0; a < 3; ++a) GBUF_RETURN_IF_ERROR(Number(path, *r->get(static_cast<size_t>(a)), "work_offsets." + name, m.workOffsetMm[w - 1][a]));
        m.workOffsetKnown[w - 1] = true;
      }
    } else {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown key '" + key + "' (name, description, dialect, travel, work_offsets, max_feed_mm_per_min, "
                    "rapid_mm_per_min, max_rpm, min_rpm, accel_mm_per_s2, accel_z_mm_per_s2, junction_deviation_mm, "
                    "arc_tolerance_mm, lookahead_blocks, tool_change_s, arcs, canned_cycles, mist_coolant)",
                    At(path, v));
    }
  }
  for (double v : {m.maxFeedMmPerMin, m.rapidMmPerMin, m.maxRpm, m.accelMmPerS2})
    if (!(v > 0)) return Status(ErrorCode::kInvalidArgument, "feeds, speeds and acceleration must be > 0", SourceLoc{path});
  if (m.minRpm < 0 || m.minRpm > m.maxRpm)
    return Status(ErrorCode::kInvalidArgument, "min_rpm must be in [0, max_rpm]", SourceLoc{path});
  return m;
}

}  // namespace jobs
