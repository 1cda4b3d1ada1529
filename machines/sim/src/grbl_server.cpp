// The simulated grbl controller behind a pty or a TCP port, on a virtual clock.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include "machines/sim/grbl_sim.h"
#include "sim_io.h"

namespace machines::sim {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using Clock = std::chrono::steady_clock;

// The virtual clock advances at most this much per loop turn: when the server thread was not
// scheduled for a while, the clock slows down instead of jumping over what should have happened.
constexpr double kMaxStepVirtualS = 0.05;
// Longest real wait in one poll: the loop also watches the stall timer and `stop`.
constexpr double kMaxPollRealS = 0.005;
// One turn of the loop when the machine is busy: replies due are written, host bytes read.
// 0.5 ms real is 20 ms of machine time at a time scale of 40, well inside what the planner
// (15 blocks) and the RX buffer hold for a host to answer.
constexpr double kTickRealS = 0.0005;

}  // namespace

struct GrblServer::Impl {
  GrblSimConfig cfg;
  GrblEngine engine;
  std::mutex mu;
  std::thread thread;
  std::atomic<bool> stop{false};
  int listenFd = -1, clientFd = -1;
  PtyPair pty;
  std::string linkPath;
  bool usePty = false;
  std::string out;  // replies not yet taken by the OS
  // After a dropped link, replies to lines the old host sent must not reach a new one: output is
  // discarded until a host writes again.
  bool muted = false;

  Impl(const GrblSimConfig& c, std::vector<Fault> f) : cfg(c), engine(c, std::move(f)) {}
  ~Impl() {
    if (listenFd >= 0) ::close(listenFd);
    if (clientFd >= 0) ::close(clientFd);
    pty.Close();
  }

  int HostFd() const { return usePty ? pty.master : clientFd; }

  void DropHost(double v, const std::function<void(const std::string&)>& log) {
    engine.HostDisconnected(v);
    out.clear();
    muted = true;
    if (usePty && pty.device) {
      if (log) log("link dropped (fault): replies muted until the host writes again");
    } else if (usePty) {
      pty.Close();
      if (Status s = pty.Open(linkPath); !s.ok() && log) log("cannot reopen the pty: " + s.message());
      if (log) log("link dropped (fault); new pty " + pty.slavePath);
    } else if (clientFd >= 0) {
      ::close(clientFd);
      clientFd = -1;
      if (log) log("link dropped");
    }
  }
};

GrblServer::GrblServer(const GrblSimConfig& cfg, std::vector<Fault> faults)
    : impl_(std::make_unique<Impl>(cfg, std::move(faults))) {}

GrblServer::~GrblServer() { Stop(); }

Status GrblServer::ListenTcp(const std::string& host, int port) {
  auto fd = ListenOn(host, port);
  if (!fd) return fd.status();
  impl_->listenFd = fd->first;
  port_ = fd->second;
  return {};
}

Status GrblServer::OpenPty(const std::string& linkPath) {
  impl_->usePty = true;
  impl_->linkPath = linkPath;
  GBUF_RETURN_IF_ERROR(impl_->pty.Open(linkPath));
  ptyPath_ = impl_->pty.slavePath;
  return {};
}

Status GrblServer::OpenDevice(const std::string& path, int baud) {
  impl_->usePty = true;
  GBUF_RETURN_IF_ERROR(impl_->pty.OpenDevice(path, baud));
  ptyPath_ = path;
  return {};
}

Status GrblServer::Serve(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& log) {
  Impl& m = *impl_;
  if (m.listenFd < 0 && !m.usePty) return Status(ErrorCode::kInvalidArgument, "the simulator has neither a port nor a pty");
  const double S = m.cfg.timeScale > 0 ? m.cfg.timeScale : 1;
  double v = 0;
  {
    std::lock_guard<std::mutex> lock(m.mu);
    m.engine.PowerUp(0);
  }
  auto realLast = Clock::now();
  Clock::time_point stallUntil{};
  bool graceSpent = false;
  const bool graceOn = S > 1 && m.cfg.hostGraceRealS > 0;
  // Brings the virtual clock and the engine up to now, in steps from event to event; stops early
  // (returns true) where a fast host would have to send for the planner not to run dry.
  auto advance = [&]() -> bool {
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - realLast).count();
    realLast = now;
    if (m.engine.stalled() && now >= stallUntil) m.engine.SetStalled(false);
    const double target = v + std::min(dt * S, kMaxStepVirtualS);
    bool waitHost = false;
    while (true) {
      const double next = m.engine.NextEventTime();
      const double step = std::min(target, std::max(next, v));
      if (graceOn && !graceSpent && m.out.empty() && m.HostFd() >= 0 && m.engine.WaitingOnHost(v, step)) {
        waitHost = true;
        break;
      }
      m.engine.AdvanceTo(step);
      v = step;
      const std::string o = m.engine.TakeOutput(v);
      m.out += o;
      if (const double st = m.engine.TakeStallRequest(); st > 0) {
        stallUntil = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(st));
        if (log) log("stalled for " + std::to_string(st) + " s (fault)");
      }
      if (m.engine.TakeDisconnectRequest()) m.DropHost(v, log);
      // Replies go out once per turn of the loop (every kTickRealS at most): a host then reads
      // several at a time, as it does from a real serial line, instead of waking for each.
      if (v >= target) break;
    }
    return waitHost;
  };
  auto flush = [&] {
    const int fd = m.HostFd();
    if (fd < 0 || m.muted) {
      m.out.clear();
      return;
    }
    while (!m.out.empty()) {
      const ssize_t n = m.usePty ? ::write(fd, m.out.data(), m.out.size()) : ::send(fd, m.out.data(), m.out.size(), MSG_NOSIGNAL);
      if (n > 0) {
        m.out.erase(0, static_cast<size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      break;  // the host does not read now: keep the rest
    }
  };
  auto readHost = [&]() -> bool {
    const int fd = m.HostFd();
    if (fd < 0) return false;
    char buf[4096];
    bool got = false;
    while (true) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n > 0) {
        m.engine.HostWrite(std::string_view(buf, static_cast<size_t>(n)), v);
        got = true;
        continue;
      }
      if (n == 0 && !m.usePty) {
        m.DropHost(v, log);
        if (log) log("host disconnected");
      } else if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR && !m.usePty) {
        m.DropHost(v, log);
      }
      break;
    }
    if (got) {
      graceSpent = false;
      m.muted = false;
    }
    return got;
  };

  while (!stop.load()) {
    // A new host on the TCP port (one at a time; a second is turned away).
    if (m.listenFd >= 0) {
      const int c = ::accept4(m.listenFd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c >= 0) {
        if (m.clientFd >= 0) {
          // The host before may have just left: read it first, so its close is seen.
          std::lock_guard<std::mutex> lock(m.mu);
          readHost();
        }
        if (m.clientFd >= 0) {
          ::close(c);
        } else {
          const int one = 1;
          ::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          m.clientFd = c;
          if (log) log("host connected");
        }
      }
    }
    double wait = kMaxPollRealS;
    bool waitHost = false;
    int hostFd = -1;
    {
      std::lock_guard<std::mutex> lock(m.mu);
      readHost();  // stamped at the virtual time the bytes were seen
      waitHost = advance();
      flush();
      hostFd = m.HostFd();
      const double next = std::min(m.engine.NextEventTime(), m.engine.NextOutputTime());
      if (std::isfinite(next)) wait = std::clamp((next - v) / S, kTickRealS, kMaxPollRealS);
    }
    if (waitHost) {
      // The host grace: wait (real time) for the host rather than let the planner run dry on a
      // clock the host's scheduling cannot keep up with.
      pollfd p{hostFd, POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(std::ceil(m.cfg.hostGraceRealS * 1000)));
      std::lock_guard<std::mutex> lock(m.mu);
      if (r <= 0 || !readHost()) {
        graceSpent = true;
        m.engine.CountHostGrace();
      }
      realLast = Clock::now();  // the wait is the host's, not the machine's
      continue;
    }
    std::vector<pollfd> fds;
    if (hostFd >= 0) fds.push_back({hostFd, static_cast<short>(POLLIN | (m.out.empty() ? 0 : POLLOUT)), 0});
    if (m.listenFd >= 0 && m.clientFd < 0) fds.push_back({m.listenFd, POLLIN, 0});
    if (fds.empty()) {
      std::this_thread::sleep_for(std::chrono::duration<double>(std::max(wait, 0.001)));
    } else {
      // ppoll: a sub-millisecond wait that still wakes the moment the host writes.
      timespec ts{static_cast<time_t>(wait), static_cast<long>((wait - std::floor(wait)) * 1e9)};
      ::ppoll(fds.data(), fds.size(), &ts, nullptr);
    }
  }
  return {};
}

void GrblServer::Start() {
  impl_->stop = false;
  impl_->thread = std::thread([this] { (void)Serve(impl_->stop); });
}

void GrblServer::Stop() {
  if (impl_->thread.joinable()) {
    impl_->stop = true;
    impl_->thread.join();
  }
}

std::vector<std::string> GrblServer::ExecutedLines() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->engine.executedLines();
}

std::vector<ExecutedLine> GrblServer::ExecutedTrace() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->engine.executedTrace();
}

GrblSimStats GrblServer::Stats() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->engine.stats();
}

}  // namespace machines::sim
