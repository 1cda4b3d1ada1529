#include "sim_io.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <netdb.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

namespace machines::sim {

using gbuf::ErrorCode;
using gbuf::Status;

Status PtyPair::Open(const std::string& link) {
  Close();
  linkPath = link;
  master = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (master < 0) return Status(ErrorCode::kLinkOpen, std::string("cannot open a pseudo-terminal: ") + std::strerror(errno));
  if (::grantpt(master) != 0 || ::unlockpt(master) != 0) {
    Close();
    return Status(ErrorCode::kLinkOpen, std::string("cannot unlock the pseudo-terminal: ") + std::strerror(errno));
  }
  char name[128];
  if (::ptsname_r(master, name, sizeof name) != 0) {
    Close();
    return Status(ErrorCode::kLinkOpen, "cannot name the pseudo-terminal");
  }
  slavePath = name;
  slaveKeep = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (slaveKeep >= 0) {
    termios t{};
    if (::tcgetattr(slaveKeep, &t) == 0) {
      ::cfmakeraw(&t);
      ::tcsetattr(slaveKeep, TCSANOW, &t);
    }
  }
  if (!link.empty()) {
    struct stat st{};
    if (::lstat(link.c_str(), &st) == 0) {
      if (!S_ISLNK(st.st_mode)) {
        Close();
        return Status(ErrorCode::kLinkOpen, link + ": exists and is not a symbolic link (the simulator will not replace it)");
      }
      ::unlink(link.c_str());
    }
    if (::symlink(name, link.c_str()) != 0) {
      const int e = errno;
      Close();
      return Status(ErrorCode::kLinkOpen, link + ": cannot link the pty there: " + std::strerror(e));
    }
  }
  return {};
}

Status PtyPair::OpenDevice(const std::string& path, int baud) {
  Close();
  device = true;
  slavePath = path;
  master = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (master < 0) return Status(ErrorCode::kLinkOpen, path + ": cannot open: " + std::strerror(errno));
  termios t{};
  if (::tcgetattr(master, &t) != 0) {
    Close();
    return Status(ErrorCode::kLinkOpen, path + ": not a serial device");
  }
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  const speed_t sp = baud >= 115200 ? B115200 : baud >= 57600 ? B57600 : baud >= 38400 ? B38400 : baud >= 19200 ? B19200 : B9600;
  ::cfsetispeed(&t, sp);
  ::cfsetospeed(&t, sp);
  ::tcsetattr(master, TCSANOW, &t);
  return {};
}

void PtyPair::Close() {
  if (master >= 0) ::close(master);
  if (slaveKeep >= 0) ::close(slaveKeep);
  master = slaveKeep = -1;
}

gbuf::Expected<std::pair<int, int>> ListenOn(const std::string& host, int port) {
  const std::string where = host + ":" + std::to_string(port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* res = nullptr;
  const std::string p = std::to_string(port);
  if (const int rc = ::getaddrinfo(host.c_str(), p.c_str(), &hints, &res); rc != 0)
    return Status(ErrorCode::kLinkOpen, where + ": cannot resolve: " + ::gai_strerror(rc));
  std::string err = "no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd, 4) != 0) {
      err = std::strerror(errno);
      ::close(fd);
      continue;
    }
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&ss), &len);
    char serv[16] = "0";
    ::getnameinfo(reinterpret_cast<sockaddr*>(&ss), len, nullptr, 0, serv, sizeof serv, NI_NUMERICSERV);
    freeaddrinfo(res);
    return std::make_pair(fd, std::atoi(serv));
  }
  freeaddrinfo(res);
  return Status(ErrorCode::kLinkOpen, where + ": cannot listen: " + err);
}

}  // namespace machines::sim
