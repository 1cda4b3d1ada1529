#include "machines/link.h"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using Clock = std::chrono::steady_clock;

// Keep-alive: a peer that vanished without a FIN (cable pulled, bridge powered off) is noticed
// after idle + count·interval seconds instead of the kernel's two hours.
constexpr int kKeepIdleS = 5;
constexpr int kKeepIntervalS = 2;
constexpr int kKeepCount = 3;

std::string Errno(int e) { return std::strerror(e); }

int PollMs(double seconds) {
  if (!(seconds > 0)) return 0;
  const double ms = std::ceil(seconds * 1000);
  return ms > 1e9 ? 1000000000 : static_cast<int>(ms);
}

double SecondsLeft(Clock::time_point deadline) {
  return std::chrono::duration<double>(deadline - Clock::now()).count();
}

Clock::time_point DeadlineIn(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(std::max(0.0, seconds)));
}

class FdLink : public Link {
 public:
  FdLink(int fd, bool socket, std::string description)
      : fd_(fd), socket_(socket), description_(std::move(description)) {}
  ~FdLink() override { Close(); }

  Status Write(std::string_view bytes, double timeoutS) override {
    if (fd_ < 0) return Lost("the link is closed");
    const auto deadline = DeadlineIn(timeoutS);
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = socket_ ? ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL)
                                : ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n > 0) {
        done += static_cast<size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return Lost("write failed: " + Errno(errno));
      const double left = SecondsLeft(deadline);
      if (left <= 0)
        return Status(ErrorCode::kTimeout, description_ + ": the OS took " + std::to_string(done) + " of " +
                                               std::to_string(bytes.size()) + " bytes within " +
                                               std::to_string(timeoutS) + " s (the peer reads nothing)");
      pollfd p{fd_, POLLOUT, 0};
      const int r = ::poll(&p, 1, PollMs(left));
      if (r < 0 && errno != EINTR) return Lost("poll failed: " + Errno(errno));
      if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLOUT))
        return Lost("the peer closed the link");
    }
    return {};
  }

  gbuf::Expected<size_t> Read(std::string& out, double timeoutS) override {
    if (fd_ < 0) return Lost("the link is closed");
    const auto deadline = DeadlineIn(timeoutS);
    while (true) {
      char buf[4096];
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n > 0) {
        out.append(buf, static_cast<size_t>(n));
        return static_cast<size_t>(n);
      }
      // A socket read of 0 is the peer's FIN; a tty read of 0 in non-blocking raw mode means
      // no data, but a pty whose other end closed returns EIO, and a USB adapter that was
      // unplugged returns EIO or reports POLLHUP.
      if (n == 0 && socket_) return Lost("the peer closed the connection");
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return Lost("read failed: " + Errno(errno));
      const double left = SecondsLeft(deadline);
      if (left <= 0) return size_t{0};
      pollfd p{fd_, POLLIN, 0};
      const int r = ::poll(&p, 1, PollMs(left));
      if (r < 0 && errno != EINTR) return Lost("poll failed: " + Errno(errno));
      if (r > 0 && !(p.revents & POLLIN) && (p.revents & (POLLERR | POLLHUP | POLLNVAL)))
        return Lost(p.revents & POLLHUP ? "the other end hung up" : "the device reports an error");
    }
  }

  void DiscardInput() override {
    if (fd_ < 0) return;
    if (!socket_) ::tcflush(fd_, TCIFLUSH);
    char buf[4096];
    while (::read(fd_, buf, sizeof buf) > 0) {
    }
  }

  std::string Describe() const override { return description_; }

  void Close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  Status Lost(const std::string& why) const { return Status(ErrorCode::kLinkLost, description_ + ": " + why); }

  int fd_;
  bool socket_;
  std::string description_;
};

bool BaudConstant(int baud, speed_t& out) {
  switch (baud) {
#define GBCAM_BAUD(n) \
  case n:             \
    out = B##n;       \
    return true;
    GBCAM_BAUD(1200) GBCAM_BAUD(2400) GBCAM_BAUD(4800) GBCAM_BAUD(9600) GBCAM_BAUD(19200)
    GBCAM_BAUD(38400) GBCAM_BAUD(57600) GBCAM_BAUD(115200) GBCAM_BAUD(230400) GBCAM_BAUD(460800)
    GBCAM_BAUD(500000) GBCAM_BAUD(576000) GBCAM_BAUD(921600) GBCAM_BAUD(1000000) GBCAM_BAUD(1500000)
    GBCAM_BAUD(2000000) GBCAM_BAUD(3000000) GBCAM_BAUD(4000000)
#undef GBCAM_BAUD
    default: return false;
  }
}

bool ParseInt(std::string_view s, int& out) {
  if (s.empty() || s.size() > 9) return false;
  int v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  out = v;
  return true;
}

}  // namespace

Status ParseFrameFormat(std::string_view text, SerialOptions& out) {
  auto bad = [&] {
    return Status(ErrorCode::kInvalidArgument, "serial frame format '" + std::string(text) +
                                                   "': expected data bits 5-8, parity N/E/O, stop bits 1-2 (e.g. 8N1)");
  };
  if (text.size() != 3) return bad();
  const char d = text[0], p = static_cast<char>(text[1] & ~0x20), s = text[2];
  if (d < '5' || d > '8' || (s != '1' && s != '2')) return bad();
  if (p != 'N' && p != 'E' && p != 'O') return bad();
  out.dataBits = d - '0';
  out.parity = p == 'N' ? Parity::kNone : p == 'E' ? Parity::kEven : Parity::kOdd;
  out.stopBits = s - '0';
  return {};
}

std::string FrameFormat(const SerialOptions& o) {
  std::string s = std::to_string(o.dataBits);
  s += o.parity == Parity::kNone ? 'N' : o.parity == Parity::kEven ? 'E' : 'O';
  s += std::to_string(o.stopBits);
  return s;
}

gbuf::Expected<std::unique_ptr<Link>> OpenSerial(const std::string& path, const SerialOptions& opt) {
  speed_t speed;
  if (!BaudConstant(opt.baud, speed))
    return Status(ErrorCode::kInvalidArgument, path + ": baud " + std::to_string(opt.baud) + " is not a standard rate");
  if (opt.dataBits < 5 || opt.dataBits > 8 || (opt.stopBits != 1 && opt.stopBits != 2))
    return Status(ErrorCode::kInvalidArgument, path + ": bad frame format " + FrameFormat(opt));
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Status(ErrorCode::kLinkOpen, path + ": cannot open: " + Errno(errno));
  auto fail = [&](const std::string& what) {
    const int e = errno;
    ::close(fd);
    return Status(ErrorCode::kLinkOpen, path + ": " + what + ": " + Errno(e));
  };
  if (!::isatty(fd)) {
    errno = ENOTTY;
    return fail("not a serial port or terminal");
  }
  if (opt.exclusive && ::ioctl(fd, TIOCEXCL) != 0) return fail("cannot take exclusive access");
  termios t{};
  if (::tcgetattr(fd, &t) != 0) return fail("cannot read its settings");
  ::cfmakeraw(&t);
  t.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag |= opt.dataBits == 5 ? CS5 : opt.dataBits == 6 ? CS6 : opt.dataBits == 7 ? CS7 : CS8;
  if (opt.parity != Parity::kNone) t.c_cflag |= PARENB;
  if (opt.parity == Parity::kOdd) t.c_cflag |= PARODD;
  if (opt.stopBits == 2) t.c_cflag |= CSTOPB;
  t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  if (opt.parity != Parity::kNone) t.c_iflag |= INPCK;
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  ::cfsetispeed(&t, speed);
  ::cfsetospeed(&t, speed);
  if (::tcsetattr(fd, TCSANOW, &t) != 0) return fail("cannot apply " + std::to_string(opt.baud) + " " + FrameFormat(opt));
  // Modem lines: a pty has none (ENOTTY/EINVAL), which is not an error for a pty.
  auto setLine = [&](SerialOptions::Line want, int bit) -> bool {
    if (want == SerialOptions::Line::kKeep) return true;
    int b = bit;
    return ::ioctl(fd, want == SerialOptions::Line::kOn ? TIOCMBIS : TIOCMBIC, &b) == 0 || errno == ENOTTY ||
           errno == EINVAL;
  };
  if (!setLine(opt.rts, TIOCM_RTS)) return fail("cannot set RTS");
  if (!setLine(opt.dtr, TIOCM_DTR)) return fail("cannot set DTR");
  std::unique_ptr<Link> link = std::make_unique<FdLink>(
      fd, false, "serial " + path + " " + std::to_string(opt.baud) + " " + FrameFormat(opt));
  return link;
}

gbuf::Expected<std::unique_ptr<Link>> OpenTcp(const std::string& host, int port, double connectTimeoutS) {
  const std::string where = host + ":" + std::to_string(port);
  if (port <= 0 || port > 65535) return Status(ErrorCode::kInvalidArgument, where + ": port out of range");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string portText = std::to_string(port);
  if (const int rc = ::getaddrinfo(host.c_str(), portText.c_str(), &hints, &res); rc != 0)
    return Status(ErrorCode::kLinkOpen, where + ": cannot resolve the host: " + ::gai_strerror(rc));
  std::string lastError = "no address";
  const auto deadline = DeadlineIn(connectTimeoutS);
  for (addrinfo* a = res; a; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      lastError = Errno(errno);
      continue;
    }
    int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = ::poll(&p, 1, PollMs(SecondsLeft(deadline)));
      if (rc == 0) {
        ::close(fd);
        freeaddrinfo(res);
        return Status(ErrorCode::kTimeout, where + ": no connection within " + std::to_string(connectTimeoutS) + " s");
      }
      int err = 0;
      socklen_t len = sizeof err;
      ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
      rc = err == 0 ? 0 : -1;
      errno = err;
    }
    if (rc != 0) {
      lastError = Errno(errno);
      ::close(fd);
      continue;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ::setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &kKeepIdleS, sizeof kKeepIdleS);
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &kKeepIntervalS, sizeof kKeepIntervalS);
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &kKeepCount, sizeof kKeepCount);
    freeaddrinfo(res);
    std::unique_ptr<Link> link = std::make_unique<FdLink>(fd, true, "tcp " + where);
    return link;
  }
  freeaddrinfo(res);
  return Status(ErrorCode::kLinkOpen, where + ": cannot connect: " + lastError);
}

Status ParseHostPort(std::string_view text, std::string& host, int& port) {
  auto bad = [&] {
    return Status(ErrorCode::kInvalidArgument, "'" + std::string(text) + "' is not HOST:PORT (e.g. 127.0.0.1:2323)");
  };
  size_t colon;
  if (!text.empty() && text.front() == '[') {
    const size_t close = text.find(']');
    if (close == std::string_view::npos || close + 1 >= text.size() || text[close + 1] != ':') return bad();
    host = std::string(text.substr(1, close - 1));
    colon = close + 1;
  } else {
    colon = text.rfind(':');
    if (colon == std::string_view::npos || colon == 0) return bad();
    host = std::string(text.substr(0, colon));
  }
  if (!ParseInt(text.substr(colon + 1), port) || port <= 0 || port > 65535) return bad();
  return {};
}

std::string Target::ToString() const {
  const char* proto = protocol == Protocol::kGrbl ? "grbl" : protocol == Protocol::kModbus ? "modbus" : "plc";
  if (transport == Transport::kTcp) return std::string(proto) + "+tcp://" + host + ":" + std::to_string(port);
  return std::string(proto) + ":" + path + "@" + std::to_string(serial.baud) + ":" + FrameFormat(serial);
}

gbuf::Expected<Target> ParseTarget(std::string_view spec, int defaultBaud) {
  Target t;
  auto bad = [&](const std::string& why) {
    return Status(ErrorCode::kInvalidArgument,
                  "--to '" + std::string(spec) + "': " + why +
                      " (grbl:/dev/ttyUSB0[@115200[:8N1]], grbl+tcp://HOST:PORT, modbus:/dev/ttyUSB0[@19200[:8N1]], "
                      "modbus+tcp://HOST:PORT, plc:DEVICE..., plc+tcp://HOST:PORT)");
  };
  const std::pair<std::string_view, Protocol> kinds[] = {
      {"grbl", Protocol::kGrbl}, {"modbus", Protocol::kModbus}, {"plc", Protocol::kPlc}};
  std::string_view rest;
  bool found = false;
  for (const auto& [name, proto] : kinds) {
    const std::string tcp = std::string(name) + "+tcp://", ser = std::string(name) + ":";
    if (spec.substr(0, tcp.size()) == tcp) {
      t.protocol = proto, t.transport = Transport::kTcp, rest = spec.substr(tcp.size()), found = true;
      break;
    }
    if (spec.substr(0, ser.size()) == ser) {
      t.protocol = proto, t.transport = Transport::kSerial, rest = spec.substr(ser.size()), found = true;
      break;
    }
  }
  if (!found) return bad("unknown kind of target");
  if (t.transport == Transport::kTcp) {
    if (Status s = ParseHostPort(rest, t.host, t.port); !s.ok()) return bad(s.message());
    return t;
  }
  t.serial.baud = defaultBaud;
  const size_t at = rest.rfind('@');
  t.path = std::string(rest.substr(0, at));
  if (t.path.empty()) return bad("no device path");
  if (at != std::string_view::npos) {
    std::string_view tail = rest.substr(at + 1);
    const size_t colon = tail.find(':');
    if (!ParseInt(tail.substr(0, colon), t.serial.baud)) return bad("baud '" + std::string(tail.substr(0, colon)) + "' is not a number");
    if (colon != std::string_view::npos)
      if (Status s = ParseFrameFormat(tail.substr(colon + 1), t.serial); !s.ok()) return bad(s.message());
  }
  speed_t unused;
  if (!BaudConstant(t.serial.baud, unused)) return bad("baud " + std::to_string(t.serial.baud) + " is not a standard rate");
  return t;
}

gbuf::Expected<std::unique_ptr<Link>> OpenTarget(const Target& t, double connectTimeoutS) {
  if (t.transport == Transport::kTcp) return OpenTcp(t.host, t.port, connectTimeoutS);
  return OpenSerial(t.path, t.serial);
}

}  // namespace machines
