// Machine profiles for the command line: a built-in name (`gbcam post --help` lists them) or a
// TOML file describing a shop's own machine (samples/machines/*.toml shows the keys).
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "machines/vfd.h"
#include "postproc/machine.h"

namespace app {

// A built-in profile by name, or a TOML file. Unknown keys and bad values are errors naming the
// key and its line.
gbuf::Expected<postproc::Machine> LoadMachine(const std::string& nameOrPath);

// A spindle VFD's Modbus register map: a built-in preset (gs20, yl620, generic) or a TOML file
// (samples/machines/vfd-*.toml lists every key; `preset = "gs20"` starts from a preset).
gbuf::Expected<machines::VfdMap> LoadVfdMap(const std::string& nameOrPath);

}  // namespace app
