// Reads VFD register maps (TOML through toml++, errors with file:line:col): the one TOML file
// format app/ owns, because a VFD map is a machines/ value and machines/ reads no files.
#include "vfd_file.h"

#include <cmath>
#include <filesystem>
#include <optional>

#include <toml++/toml.h>

#include "gbuf/file_io.h"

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
  if (!v || !std::isfinite(*v)) return {ErrorCode::kInvalidArgument, "'" + key + "' must be a number", At(path, n)};
  out = *v;
  return {};
}

gbuf::Expected<toml::table> ReadToml(const std::string& path) {
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return bytes.status();
  try {
    return toml::parse(*bytes, std::string_view(path));
  } catch (const toml::parse_error& e) {
    return Status(ErrorCode::kSyntax, std::string(e.description()),
                  SourceLoc{path, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)});
  }
}

}  // namespace

gbuf::Expected<machines::VfdMap> LoadVfdMap(const std::string& nameOrPath) {
  if (const machines::VfdMap* m = machines::FindVfdPreset(nameOrPath)) return *m;
  std::error_code ec;
  if (!std::filesystem::exists(nameOrPath, ec)) {
    std::string names;
    for (const auto& n : machines::VfdPresetNames()) names += (names.empty() ? "" : ", ") + n;
    return Status(ErrorCode::kInvalidArgument, "'" + nameOrPath + "' is neither a built-in VFD map (" + names + ") nor a map file");
  }
  const std::string& path = nameOrPath;
  auto parsed = ReadToml(path);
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
