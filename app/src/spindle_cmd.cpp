// gbcam spindle: a VFD over Modbus.
#include "machines_cmds.h"

namespace app {

int Fail(const std::string& message);

int RunSpindle(const SpindleArgs& a) {
  (void)a;
  return Fail("spindle: not built yet");
}

}  // namespace app
