// Machine profiles for the command line: a built-in name (`gbcam post --help` lists them) or a
// TOML file describing a shop's own machine (samples/machines/*.toml shows the keys).
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "postproc/machine.h"

namespace jobs {

// A built-in profile by name, or a TOML file. Unknown keys and bad values are errors naming the
// key and its line.
gbuf::Expected<postproc::Machine> LoadMachine(const std::string& nameOrPath);

}  // namespace jobs
