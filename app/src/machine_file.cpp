// The only translation unit that includes toml++ for machine files.
#include "machine_file.h"

#include "toml_file.h"

#include <filesystem>

#include "gbuf/file_io.h"
#include "postproc/dialect.h"

namespace app {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

namespace {

SourceLoc At(const std::string& path, const toml::node& n) {
  return SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

Status Number(const std::string& path, const toml::node& n, const std::string& key, double& out) {
  const std::optional<double> v = n.value<double>();
  if (!v || !std::isfinite(*v))
    return {ErrorCode::kInvalidArgument, "'" + key + "' must be a number", At(path, n)};
  out = *v;
  return {};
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
    } else {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown key '" + key + "' (name, description, dialect, travel, max_feed_mm_per_min, "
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

gbuf::Expected<machines::VfdMap> LoadVfdMap(const std::string& nameOrPath) {
  if (const machines::VfdMap* m = machines::FindVfdPreset(nameOrPath)) return *m;
  std::error_code ec;
  if (!std::filesystem::exists(nameOrPath, ec)) {
    std::string names;
    for (const auto& n : machines::VfdPresetNames()) names += (names.empty() ? "" : ", ") + n;
    return Status(ErrorCode::kInvalidArgument, "'" + nameOrPath + "' is neither a built-in VFD map (" + names + ") nor a map file");
  }
  const std::string& path = nameOrPath;
  auto parsed = ReadTomlFile(path);
  if (!parsed) return parsed.status();
  const toml::table& t = *parsed;
  machines::VfdMap m;
  if (const toml::node* p = t.get("preset")) {
    const std::optional<std::string> s = p->value<std::string>();
    const machines::VfdMap* base = s ? machines::FindVfdPreset(*s) : nullptr;
    if (!base) return Status(ErrorCode::kInvalidArgument, "'preset' must name a built-in VFD map", At(path, *p));
    m = *base;
  }
  m.name = std::filesystem::path(path).stem().string();
  auto reg = [&](const toml::node& v, const std::string& key, int& out) -> Status {
    const std::optional<int64_t> n = v.value<int64_t>();
    if (!n || *n < -1 || *n > 0xFFFF)
      return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a register address 0..65535 (0x2000 style allowed), or -1 for none", At(path, v));
    out = static_cast<int>(*n);
    return {};
  };
  auto word = [&](const toml::node& v, const std::string& key, uint16_t& out) -> Status {
    const std::optional<int64_t> n = v.value<int64_t>();
    if (!n || *n < 0 || *n > 0xFFFF)
      return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a 16-bit value 0..65535", At(path, v));
    out = static_cast<uint16_t>(*n);
    return {};
  };
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    if (key == "preset") continue;
    if (key == "name" || key == "description" || key == "read" || key == "write") {
      const std::optional<std::string> s = v.value<std::string>();
      if (!s) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a string", At(path, v));
      if (key == "name") m.name = *s;
      if (key == "description") m.description = *s;
      if (key == "read") {
        if (*s != "holding" && *s != "input")
          return Status(ErrorCode::kInvalidArgument, "'read' must be \"holding\" (function 03) or \"input\" (function 04)", At(path, v));
        m.readInputRegisters = *s == "input";
      }
      if (key == "write") {
        if (*s == "auto") m.write = machines::VfdWrite::kAuto;
        else if (*s == "single") m.write = machines::VfdWrite::kSingle;
        else if (*s == "multi") m.write = machines::VfdWrite::kMulti;
        else return Status(ErrorCode::kInvalidArgument, "'write' must be \"auto\", \"single\" (function 06) or \"multi\" (function 16)", At(path, v));
      }
    } else if (key == "control_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.controlRegister));
    } else if (key == "set_point_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.setPointRegister));
    } else if (key == "fault_reset_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.faultResetRegister));
    } else if (key == "status_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.statusRegister));
    } else if (key == "output_frequency_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.outputFrequencyRegister));
    } else if (key == "output_current_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.outputCurrentRegister));
    } else if (key == "fault_code_register") { GBUF_RETURN_IF_ERROR(reg(v, key, m.faultCodeRegister));
    } else if (key == "run_forward") { GBUF_RETURN_IF_ERROR(word(v, key, m.runForward));
    } else if (key == "run_reverse") { GBUF_RETURN_IF_ERROR(word(v, key, m.runReverse));
    } else if (key == "stop") { GBUF_RETURN_IF_ERROR(word(v, key, m.stop));
    } else if (key == "fault_reset") { GBUF_RETURN_IF_ERROR(word(v, key, m.faultResetValue));
    } else if (key == "running_mask") { GBUF_RETURN_IF_ERROR(word(v, key, m.runningMask));
    } else if (key == "reverse_mask") { GBUF_RETURN_IF_ERROR(word(v, key, m.reverseMask));
    } else if (key == "fault_mask") { GBUF_RETURN_IF_ERROR(word(v, key, m.faultMask));
    } else if (key == "hz_per_count") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.hzPerCount));
    } else if (key == "output_hz_per_count") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.outputHzPerCount));
    } else if (key == "amps_per_count") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.ampsPerCount));
    } else if (key == "max_hz") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.maxHz));
    } else if (key == "min_hz") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.minHz));
    } else if (key == "rpm_per_hz") { GBUF_RETURN_IF_ERROR(Number(path, v, key, m.rpmPerHz));
    } else {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown key '" + key + "' (preset, name, description, read, write, control_register, run_forward, "
                    "run_reverse, stop, fault_reset_register, fault_reset, set_point_register, hz_per_count, max_hz, "
                    "min_hz, rpm_per_hz, status_register, running_mask, reverse_mask, fault_mask, "
                    "output_frequency_register, output_hz_per_count, output_current_register, amps_per_count, "
                    "fault_code_register)",
                    At(path, v));
    }
  }
  if (Status s = machines::CheckVfdMap(m); !s.ok()) return Status(s.code(), s.message(), SourceLoc{path});
  return m;
}

}  // namespace app
