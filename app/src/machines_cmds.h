// The subcommands that drive machines: send (stream a program to a grbl controller or the
// PLC-style job link), controller-sim (the simulated grbl and Modbus controllers), spindle
// (a Modbus VFD). Each returns the process exit status.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace app {

// gbcam send PROGRAM --to TARGET. Exit 0: every line acknowledged and the machine at rest;
// 1: nothing was sent (bad input, no link, the controller refused to start); 4: the job stopped
// part-way (the message names the line, its move and why, and the line to resume at).
struct SendArgs {
  std::string program;
  std::string to;
  std::string from;           // dialect the program was written for (default grbl)
  std::string machine;        // profile for the time estimate (acceleration, look-ahead)
  bool check = false;         // grbl $C dry run
  int fromLine = 0;           // resume at this line, modal state rebuilt first
  double spinUpS = 3;         // resume: dwell after starting the spindle
  std::optional<double> safeZ;  // resume: travel height (default: the program's highest Z so far)
  bool unlock = false, home = false;
  bool sendResponse = false;  // one line per reply instead of character counting
  bool stripComments = false;
  bool keepGoing = false;     // do not stop at the first error (check mode never stops)
  bool autoResume = false;    // send cycle start at program pauses (M0): simulators only
  int baud = 115200;
  double timeoutScale = 1;    // multiplies every time limit (slow links, radio bridges)
  int plcUnit = 2;            // plc targets: the controller's Modbus unit id
  std::string dtr, rts;       // serial modem lines after opening: on, off, or "" to keep them
};
int RunSend(const SendArgs& a);

struct ControllerSimArgs {
  std::string kind;    // grbl | modbus
  std::string listen;  // [HOST:]PORT (default host 127.0.0.1)
  std::string pty;     // path to link the pty at
  std::string serial;  // an existing serial device (a socat pty end, an adapter)
  std::string log;     // executed-line log (grbl), rewritten atomically as it grows
  std::vector<std::string> faults;
  int baud = 115200;
  double timeScale = 1;
  int statusMask = 1;  // grbl $10
  bool homing = false;
  double accel = 500, maxRate = 5000;
  double duration = 0;  // seconds; 0: until interrupted
  // modbus
  std::string vfd = "generic";  // preset or TOML register map
  int vfdUnit = 1, plcUnit = 2;
  bool refuseMultiWrite = false;  // the VFD answers function 16 with "illegal function"
};
int RunControllerSim(const ControllerSimArgs& a);

struct SpindleArgs {
  std::string to;
  std::string vfd = "generic";  // preset name or TOML register map
  int unit = 1;
  std::optional<double> rpm;
  bool ccw = false;
  bool stop = false;
  bool status = false;
  bool resetFault = false;
  bool wait = false;        // --rpm: wait until the drive reports the speed
  double waitS = 20;
  int baud = 19200;
  double timeoutS = 0.5;    // per Modbus request
  bool rs485 = false;       // ask the serial driver for RS-485 mode (direction switching)
};
int RunSpindle(const SpindleArgs& a);

// `gbcam demo`'s last step: the program it wrote, posted for grbl when it was written for
// another dialect, streamed into the simulated grbl controller on a pty; prints the result.
int StreamDemoProgram(const std::string& outDir, const std::string& programPath, const std::string& dialect);

}  // namespace app
