// Transport pieces the simulators share: a pseudo-terminal pair with its device linked at a
// path, and a listening TCP socket.
#pragma once

#include <string>
#include <utility>

#include "gbuf/base/status.h"

namespace machines::sim {

// The master side stays with the simulator; hosts open the slave (at slavePath, or through the
// symlink at linkPath). The simulator keeps a slave descriptor open in raw mode, so the line
// discipline never echoes or translates and a host closing its side does not end the pty.
struct PtyPair {
  int master = -1;
  int slaveKeep = -1;
  std::string slavePath, linkPath;
  bool device = false;  // an existing serial device (a socat pty end, an RS-485 adapter), not our pty
  gbuf::Status Open(const std::string& link);
  // Serves on an existing serial device instead, in raw mode at `baud` 8N1 (a pty ignores it).
  gbuf::Status OpenDevice(const std::string& path, int baud);
  void Close();
};

// A non-blocking listening socket on HOST:PORT (port 0: a free one). Returns fd and port.
gbuf::Expected<std::pair<int, int>> ListenOn(const std::string& host, int port);

}  // namespace machines::sim
