// Tool libraries: a shop's tools in a TOML file, one [[tool]] table each, so a job names a tool
// by number or name instead of repeating its spec (samples/tools/library.toml shows the keys).
//
//   [[tool]]
//   number = 2                 # the T number programs use
//   name = "ball-6"            # what --tool may say instead of a spec
//   kind = "ball"              # flat ball bull vee taperball
//   diameter = 6               # mm
//   corner_radius = 1          # bull
//   angle = 90                 # vee: included angle; taperball: half angle per side (degrees)
//   tip_diameter = 2           # vee: flat tip; taperball: ball diameter
//   flutes = 2
//   flute_length = 18          # mm; shank_diameter, reach (tip to holder face), holder_diameter
//
// or, instead of kind/diameter/..., `spec = "ball:6,flute=18"` (the command-line form).
// Every value goes through cam::ParseToolSpec, so the library and the command line accept
// exactly the same tools. Unknown keys, bad values and repeated numbers or names are errors
// naming the file, line and key.
#pragma once

#include <map>
#include <string>

#include "cam/cutter.h"
#include "gbuf/base/status.h"

namespace jobs {

struct ToolLibrary {
  std::map<int, cam::Cutter> byNumber;
  std::map<std::string, int> numberOfName;
  std::string path;
};

gbuf::Expected<ToolLibrary> LoadToolLibrary(const std::string& path);

// A tool from `spec`: "T<N>" or a name from the library when one is given, else a spec.
gbuf::Expected<cam::Cutter> ResolveTool(const std::string& spec, const ToolLibrary* library);

}  // namespace jobs
