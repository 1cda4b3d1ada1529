// gbcam send: stream a program to a grbl controller (serial, pty or TCP) or to the PLC-style job
// link, with progress, an ETA from the cycle-time model, and resume from a line.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <poll.h>
#include <termios.h>
#include <thread>
#include <tuple>
#include <unistd.h>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "jobs/machine_file.h"
#include "machines/link.h"
#include "machines/modbus.h"
#include "machines/plc.h"
#include "machines/streamer.h"
#include "machines_cmds.h"
#include "jobs/runner.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"
#include "postproc/resume.h"
#include "jobs/send_program.h"

namespace app {

int Fail(const std::string& message);  // commands.h

namespace {

std::atomic<machines::Streamer*> gStreamer{nullptr};
std::atomic<bool> gCancel{false};

extern "C" void SendOnInterrupt(int) {
  gCancel.store(true);
  if (machines::Streamer* s = gStreamer.load()) s->Cancel();
  std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}

std::string Clock(double s) {
  if (!(s >= 0) || !std::isfinite(s)) return "--:--";
  if (s < 60) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f s", s);
    return b;
  }
  const long t = std::lround(s);
  char b[32];
  if (t >= 3600) {
    std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  } else {
    std::snprintf(b, sizeof b, "%ld:%02ld", t / 60, t % 60);
  }
  return b;
}

// A progress line: rewritten in place on a terminal, a plain line every 10 s otherwise.
class SendProgress {
 public:
  explicit SendProgress(bool announcePauses) : tty_(::isatty(2) != 0), announcePauses_(announcePauses) {}
  void operator()(const machines::StreamProgress& p) {
    const int total = std::max(1, p.lastLine - p.firstLine + 1);
    const int done = std::clamp((p.executingLine > 0 ? p.executingLine : p.firstLine) - p.firstLine, 0, total);
    const double pct = 100.0 * done / total;
    std::string state = p.hasStatus ? machines::GrblStateName(p.status.state) : "-";
    if (p.hasStatus && p.status.subState >= 0) state += ":" + std::to_string(p.status.subState);
    char line[256];
    std::snprintf(line, sizeof line, "send %5.1f%%  line %d/%d  elapsed %s  ETA %s  %s  F%.0f S%.0f", pct,
                  std::max(p.executingLine, p.firstLine), p.lastLine, Clock(p.elapsedS).c_str(),
                  p.etaS >= 0 ? Clock(p.etaS).c_str() : "?", state.c_str(), p.status.feed,
                  std::max(0.0, p.status.spindleRpm));
    if (p.paused && !pauseShown_ && announcePauses_) {
      pauseShown_ = true;
      std::fprintf(stderr, "%s[gbcam] the program paused the machine (M0, e.g. a tool change) at line %d: press ~ (or r) "
                           "here or cycle start on the machine to continue\n", tty_ && shown_ ? "\n" : "",
                   p.pausedLine);
    }
    if (!p.paused) pauseShown_ = false;
    if (tty_) {
      std::fprintf(stderr, "\r[gbcam] %-100s", line);
      std::fflush(stderr);
      shown_ = true;
    } else if (p.elapsedS - lastPlain_ >= 10) {
      lastPlain_ = p.elapsedS;
      std::fprintf(stderr, "[gbcam] %s\n", line);
    }
  }
  void End() {
    if (tty_ && shown_) std::fprintf(stderr, "\n");
  }

 private:
  bool tty_, announcePauses_;
  bool shown_ = false, pauseShown_ = false;
  double lastPlain_ = 0;
};

// On a terminal: keys act on the running job as real-time commands.
class Keyboard {
 public:
  explicit Keyboard(machines::Streamer& s) : s_(s) {
    if (!::isatty(0) || ::tcgetattr(0, &saved_) != 0) return;
    termios t = saved_;
    t.c_lflag &= ~static_cast<tcflag_t>(ICANON | ECHO);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (::tcsetattr(0, TCSANOW, &t) != 0) return;
    active_ = true;
    std::fprintf(stderr, "[gbcam] keys: space/! hold, ~ resume, +/- feed 10%%, 0 feed 100%%, ]/[ spindle 10%%, = spindle 100%%, "
                         "1/5/2 rapids 100/50/25%%, q stop\n");
    thread_ = std::thread([this] { Loop(); });
  }
  ~Keyboard() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (active_) ::tcsetattr(0, TCSANOW, &saved_);
  }

 private:
  void Loop() {
    using machines::Realtime;
    while (!stop_) {
      pollfd p{0, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      char c;
      if (::read(0, &c, 1) != 1) continue;
      switch (c) {
        case ' ': case '!': s_.SendRealtime(Realtime::kFeedHold); break;
        case '~': case 'r': s_.SendRealtime(Realtime::kCycleStart); break;
        case '+': s_.SendRealtime(Realtime::kFeedPlus10); break;
        case '-': s_.SendRealtime(Realtime::kFeedMinus10); break;
        case '0': s_.SendRealtime(Realtime::kFeed100); break;
        case ']': s_.SendRealtime(Realtime::kSpindlePlus10); break;
        case '[': s_.SendRealtime(Realtime::kSpindleMinus10); break;
        case '=': s_.SendRealtime(Realtime::kSpindle100); break;
        case '1': s_.SendRealtime(Realtime::kRapid100); break;
        case '5': s_.SendRealtime(Realtime::kRapid50); break;
        case '2': s_.SendRealtime(Realtime::kRapid25); break;
        case 'q': s_.Cancel(); break;
        default: break;
      }
    }
  }
  machines::Streamer& s_;
  termios saved_{};
  bool active_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

int SendToPlc(const SendArgs& a, const machines::Target& target, const jobs::SendProgram& sp, const std::vector<std::string>& preamble,
              int firstLine);

}  // namespace

int RunSend(const SendArgs& a) {
  if (a.program.empty()) return Fail("a PROGRAM to send is required");
  if (a.to.empty()) return Fail("--to TARGET is required (grbl:/dev/ttyUSB0@115200, grbl+tcp://HOST:PORT, plc+tcp://HOST:PORT)");
  auto target = machines::ParseTarget(a.to, a.baud);
  if (!target) return Fail(target.status().ToString());
  if (target->protocol == machines::Protocol::kModbus)
    return Fail("--to " + a.to + ": a modbus target is a device (gbcam spindle), not a controller to send programs to; use plc+tcp:// for the PLC job link");
  if (a.fromLine < 0) return Fail("--from-line must be >= 1");
  if (!(a.timeoutScale > 0) || !std::isfinite(a.timeoutScale)) return Fail("--timeout-scale must be > 0");
  std::optional<postproc::Machine> machine;
  if (!a.machine.empty()) {
    auto m = jobs::LoadMachine(a.machine);
    if (!m) return Fail(m.status().ToString());
    machine = *m;
  }
  const std::string from = !a.from.empty() ? a.from : "grbl";
  if (!postproc::FindDialect(from)) return Fail("unknown --from dialect '" + from + "' (" + postproc::DialectList() + ")");
  auto sp = jobs::LoadSendProgram(a.program, from, machine);
  if (!sp) return Fail(sp.status().ToString());
  for (const std::string& w : sp->warnings) std::fprintf(stderr, "gbcam: warning: %s\n", w.c_str());

  // Resume: the modal state and an approach first.
  std::vector<std::string> preamble;
  int firstLine = 1;
  if (a.fromLine > 0) {
    if (!sp->readOk)
      return Fail(a.program + ": --from-line needs the program's modal state, but the reader refuses the program: " + sp->readError);
    postproc::ResumeOptions ro;
    ro.reader.dialect = postproc::FindDialect(from);
    ro.dialect = ro.reader.dialect;
    ro.safeZMm = a.safeZ;
    ro.spinUpS = a.spinUpS;
    auto plan = postproc::PlanResume(sp->text, a.program, a.fromLine, ro);
    if (!plan) return Fail(plan.status().ToString());
    for (const std::string& n : plan->notes) std::fprintf(stderr, "gbcam: resume: %s\n", n.c_str());
    preamble = plan->preamble;
    firstLine = plan->line;
    std::printf("resume    at line %d of %zu, after %zu lines that rebuild the modal state and approach:\n", firstLine,
                sp->program.lines.size(), preamble.size());
    for (const std::string& l : preamble) std::printf("          %s\n", l.c_str());
  }
  if (target->protocol == machines::Protocol::kPlc) return SendToPlc(a, *target, *sp, preamble, firstLine);

  for (const auto& [arg, line, name] : {std::tuple{&a.dtr, &target->serial.dtr, "--dtr"}, std::tuple{&a.rts, &target->serial.rts, "--rts"}}) {
    if (arg->empty()) continue;
    if (*arg != "on" && *arg != "off") return Fail(std::string(name) + " must be on or off, got '" + *arg + "'");
    *line = *arg == "on" ? machines::SerialOptions::Line::kOn : machines::SerialOptions::Line::kOff;
  }
  auto link = machines::OpenTarget(*target, 5.0 * a.timeoutScale);
  if (!link) return Fail(link.status().ToString());
  machines::StreamOptions o;
  o.flow = a.sendResponse ? machines::FlowControl::kSendResponse : machines::FlowControl::kCharacterCounting;
  o.checkMode = a.check;
  o.stopOnError = !a.keepGoing && !a.check;
  o.unlock = a.unlock;
  o.home = a.home;
  o.stripComments = a.stripComments;
  o.resumePauses = a.autoResume;
  o.preamble = preamble;
  o.firstLine = firstLine;
  o.lineSeconds = sp->lineSeconds;
  o.lineBlocks = sp->lineBlocks;
  o.programVerified = sp->readOk;
  for (double* t : {&o.writeTimeoutS, &o.connectWaitS, &o.resetTimeoutS, &o.silenceTimeoutS, &o.idleReplyTimeoutS,
                    &o.commandTimeoutS, &o.homeTimeoutS, &o.holdTimeoutS})
    *t *= a.timeoutScale;

  double plannedS = 0;  // the model's time for the lines this send covers
  for (size_t l = static_cast<size_t>(firstLine); l <= sp->lineSeconds.size(); ++l) plannedS += sp->lineSeconds[l - 1];
  std::printf("send      %s -> %s, %s%s, %zu lines%s\n", a.program.c_str(), (*link)->Describe().c_str(),
              a.sendResponse ? "send-response" : "character counting", a.check ? ", check mode ($C)" : "",
              sp->program.lines.size() - static_cast<size_t>(firstLine) + 1,
              plannedS > 0 ? (", planned " + Clock(plannedS)).c_str() : "");
  std::fflush(stdout);
  machines::Streamer streamer;
  gStreamer.store(&streamer);
  gCancel.store(false);
  auto previous = std::signal(SIGINT, SendOnInterrupt);
  SendProgress progress(!a.autoResume);
  machines::StreamResult r;
  {
    Keyboard keys(streamer);
    r = streamer.Stream(**link, sp->program, a.program, o, [&](const machines::StreamProgress& p) { progress(p); });
  }
  progress.End();
  std::signal(SIGINT, previous);
  gStreamer.store(nullptr);
  (*link)->Close();
  if (!r.firmware.empty()) std::printf("control   grbl %s\n", r.firmware.c_str());
  if (!r.settingsNote.empty()) std::printf("note      %s\n", r.settingsNote.c_str());
  for (const std::string& m : r.messages) std::printf("message   [MSG:%s]\n", m.c_str());
  if (a.check) {
    for (const machines::LineError& e : r.errors)
      std::printf("check     %s:%d: error:%d (%s)\n", a.program.c_str(), e.line, e.code, e.text.c_str());
  }
  if (!r.status.ok()) {
    std::printf("stopped   %s after %s: %lld lines acknowledged (last %d)\n", machines::StopReasonName(r.reason),
                Clock(r.elapsedS).c_str(), static_cast<long long>(r.linesAcked), r.lastAckedLine);
    Fail(r.status.ToString());
    return r.reason == machines::StopReason::kRefused || r.linesAcked == 0 ? 1 : 4;
  }
  std::printf("done      %lld lines acknowledged in %s%s; at most %d bytes in flight (RX buffer %d)\n",
              static_cast<long long>(r.linesAcked), Clock(r.elapsedS).c_str(), a.check ? " (check mode: nothing moved)" : "",
              r.maxBytesInFlight, o.rxBufferBytes);
  return 0;
}

namespace {

int SendToPlc(const SendArgs& a, const machines::Target& target, const jobs::SendProgram& sp, const std::vector<std::string>& preamble,
              int firstLine) {
  if (a.check) return Fail("--check is grbl's check mode; the PLC job link has none");
  machines::ModbusOptions mo;
  mo.unit = a.plcUnit;
  mo.responseTimeoutS = 0.5 * a.timeoutScale;
  auto client = machines::ModbusClient::Open(target, mo);
  if (!client) return Fail(client.status().ToString());
  if (a.unlock) {
    if (auto s = machines::SendPlcCommand(**client, machines::plc::kReset); !s.ok()) return Fail(s.ToString());
  }
  machines::PlcStreamOptions po;
  po.preamble = preamble;
  po.firstLine = firstLine;
  po.lineSeconds = sp.lineSeconds;
  po.stallTimeoutS *= a.timeoutScale;
  po.resumePauses = a.autoResume;
  std::printf("send      %s -> %s (PLC job link), %zu lines\n", a.program.c_str(), (*client)->Describe().c_str(),
              sp.program.lines.size() - static_cast<size_t>(firstLine) + 1);
  std::fflush(stdout);
  gCancel.store(false);
  auto previous = std::signal(SIGINT, SendOnInterrupt);
  const bool tty = ::isatty(2) != 0;
  double lastPrint = -1;
  const auto t0 = std::chrono::steady_clock::now();
  const machines::PlcStreamResult r = machines::StreamToPlc(
      **client, sp.program, a.program, po, &gCancel, [&](const machines::PlcStatus& st, int line) {
        const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (tty ? t - lastPrint < 0.25 : t - lastPrint < 10) return;
        lastPrint = t;
        std::fprintf(stderr, tty ? "\r[gbcam] send  line %d/%zu  %s  queue %d/%d free  X%.3f Y%.3f Z%.3f   " : "[gbcam] send  line %d/%zu  %s  queue %d/%d free  X%.3f Y%.3f Z%.3f\n",
                     line, sp.program.lines.size(), machines::PlcStateName(st.state), st.freeSlots, st.capacity,
                     st.posMm[0], st.posMm[1], st.posMm[2]);
      });
  if (tty && lastPrint >= 0) std::fprintf(stderr, "\n");
  std::signal(SIGINT, previous);
  if (!r.status.ok()) {
    std::printf("stopped   after %.1f s: %lld blocks queued, %lld completed\n", r.elapsedS, static_cast<long long>(r.linesQueued),
                static_cast<long long>(r.linesCompleted));
    Fail(r.status.ToString());
    return r.linesQueued == 0 ? 1 : 4;
  }
  std::printf("done      %lld blocks queued and completed in %.1f s (%lld times the queue was full)\n",
              static_cast<long long>(r.linesQueued), r.elapsedS, static_cast<long long>(r.busyRetries));
  return 0;
}

}  // namespace

}  // namespace app
