// A program as `gbcam send` streams it: its lines with their line -> move map, and per line the
// time and planner blocks the cycle-time model gives (for the ETA and the line a stop is at).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "postproc/machine.h"
#include "toolpath/program.h"

namespace jobs {

struct SendProgram {
  std::string text;
  toolpath::Program program;
  std::vector<double> lineSeconds;   // empty when the reader refuses the program
  std::vector<int32_t> lineBlocks;
  double plannedS = 0;
  bool readOk = false;               // the strict reader accepts every line
  std::string readError;
  std::vector<std::string> warnings;
};

// Reads the file (kFileOpen etc. on failure). A program the strict reader refuses is still sent
// (a controller may take words the reader does not), without ETA, with a warning.
gbuf::Expected<SendProgram> LoadSendProgram(const std::string& path, const std::string& dialect,
                                            const std::optional<postproc::Machine>& machine);

}  // namespace jobs
