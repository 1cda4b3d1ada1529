// Spindle VFD register maps for `gbcam spindle` and `gbcam controller-sim modbus`.
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "machines/vfd.h"

namespace app {

// A spindle VFD's Modbus register map: a built-in preset (gs20, yl620, generic) or a TOML file
// (samples/machines/vfd-*.toml lists every key; `preset = "gs20"` starts from a preset). Unknown
// keys and bad values are errors naming the key and its line.
gbuf::Expected<machines::VfdMap> LoadVfdMap(const std::string& nameOrPath);

}  // namespace app
