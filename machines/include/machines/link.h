// Links to controllers and devices: serial ports (termios), pseudo-terminals and TCP.
//
// A Link moves bytes and nothing else; it knows no protocol. Every call that waits takes a time
// limit in seconds and returns kTimeout when it passes (a read that finds nothing in time is not
// an error: it returns 0 bytes). A link that goes away — the peer closed the socket, the USB
// adapter was unplugged, the other end of a pty was closed, a TCP peer stopped answering
// keep-alives — is reported as kLinkLost by the next Read or Write, naming the link.
//
// Threads: a Link is used by one thread at a time (the streamer's). Not copyable.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "gbuf/base/status.h"

namespace machines {

enum class Parity { kNone, kEven, kOdd };

// Serial line settings. Baud must be one termios knows (1200 … 4000000).
struct SerialOptions {
  int baud = 115200;
  int dataBits = 8;  // 5..8
  Parity parity = Parity::kNone;
  int stopBits = 1;  // 1 or 2
  // Modem lines after opening. Most Arduino boards reset when DTR rises (grbl then prints its
  // banner); kKeep leaves them as the driver set them.
  enum class Line { kKeep, kOn, kOff };
  Line rts = Line::kKeep;
  Line dtr = Line::kKeep;
  // TIOCEXCL: a second program opening the same port fails instead of interleaving its bytes
  // with ours (two senders on one port is a classic source of corrupted lines).
  bool exclusive = true;
};

// "8N1", "7E2": data bits, parity (N/E/O), stop bits.
gbuf::Status ParseFrameFormat(std::string_view text, SerialOptions& out);
std::string FrameFormat(const SerialOptions& o);  // "8N1"

class Link {
 public:
  virtual ~Link() = default;
  Link() = default;
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  // Writes every byte, waiting at most `timeoutS` in all for the OS to take them.
  virtual gbuf::Status Write(std::string_view bytes, double timeoutS) = 0;
  // Waits at most `timeoutS` for input and appends what is there (≥ 1 byte) to `out`; returns
  // the count, 0 when nothing came in time. kLinkLost when the link is gone.
  virtual gbuf::Expected<size_t> Read(std::string& out, double timeoutS) = 0;
  // Discards input the OS holds and has not been read (stale replies from an earlier session).
  virtual void DiscardInput() = 0;
  // "serial /dev/ttyUSB0 115200 8N1", "tcp 127.0.0.1:2323".
  virtual std::string Describe() const = 0;
  virtual void Close() = 0;
};

// Opens a serial port or pseudo-terminal in raw mode (no echo, no line editing, no flow control,
// no CR/LF translation). kLinkOpen names the path and the OS error; a pty accepts any baud.
gbuf::Expected<std::unique_ptr<Link>> OpenSerial(const std::string& path, const SerialOptions& opt);

// Connects to HOST:PORT (names resolved; IPv4 or IPv6) within `connectTimeoutS`. TCP_NODELAY
// (a line is a few bytes and must not wait for Nagle) and keep-alives that declare a silent peer
// lost after ~11 s (idle 5 s, then 3 probes 2 s apart).
gbuf::Expected<std::unique_ptr<Link>> OpenTcp(const std::string& host, int port, double connectTimeoutS);

// Where to find a controller or device, as the command line writes it:
//   grbl:/dev/ttyUSB0[@115200[:8N1]]     grbl over a serial port or pty
//   grbl+tcp://HOST:PORT                  grbl over TCP (a serial bridge or a simulator)
//   modbus:/dev/ttyUSB0[@19200[:8N1]]     Modbus RTU
//   modbus+tcp://HOST:PORT                Modbus TCP
//   plc:/dev/... and plc+tcp://HOST:PORT  the PLC-style job link (Modbus RTU / TCP)
enum class Protocol { kGrbl, kModbus, kPlc };
enum class Transport { kSerial, kTcp };
struct Target {
  Protocol protocol = Protocol::kGrbl;
  Transport transport = Transport::kSerial;
  std::string path;  // serial
  SerialOptions serial;
  std::string host;  // tcp
  int port = 0;
  std::string ToString() const;
};
// kInvalidArgument naming what is wrong. `defaultBaud` applies when the spec gives none.
gbuf::Expected<Target> ParseTarget(std::string_view spec, int defaultBaud);

// Opens a serial or TCP target (the protocol is the caller's business).
gbuf::Expected<std::unique_ptr<Link>> OpenTarget(const Target& t, double connectTimeoutS);

// "HOST:PORT" (also "[::1]:502"); kInvalidArgument otherwise.
gbuf::Status ParseHostPort(std::string_view text, std::string& host, int& port);

}  // namespace machines
