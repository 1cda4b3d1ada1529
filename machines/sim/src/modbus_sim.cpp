#include "machines/sim/modbus_sim.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <poll.h>
#include <sys/socket.h>
#include <thread>
#include <unistd.h>

#include <modbus/modbus.h>

#include "machines/plc.h"
#include "sim_io.h"

namespace machines::sim {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using Clock = std::chrono::steady_clock;

// An RTU frame that stops arriving half-way is dropped after this much silence (Modbus RTU ends
// a frame after 3.5 character times; a pty delivers a frame at once, so 50 ms is generous).
constexpr double kRtuFrameGapS = 0.05;

uint16_t Crc16(const uint8_t* p, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int b = 0; b < 8; ++b) crc = (crc & 1) ? static_cast<uint16_t>((crc >> 1) ^ 0xA001) : static_cast<uint16_t>(crc >> 1);
  }
  return crc;
}

uint16_t Be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

struct TcpClient {
  int fd = -1;
  modbus_t* ctx = nullptr;
  std::string buf;
};

}  // namespace

struct ModbusSimServer::Impl {
  ModbusSimConfig cfg;
  std::mutex mu;
  std::thread thread;
  std::atomic<bool> stop{false};
  int listenFd = -1;
  std::vector<TcpClient> clients;
  PtyPair pty;
  bool rtu = false;
  modbus_t* rtuCtx = nullptr;
  std::string rtuBuf;
  Clock::time_point rtuLast = Clock::now();

  modbus_mapping_t* vfdRegs = nullptr;
  int vfdBase = 0;
  VfdSimState vfd;

  modbus_mapping_t* plcRegs = nullptr;
  GrblEngine engine;
  std::deque<std::pair<uint32_t, std::string>> queue;
  std::deque<uint32_t> fed;  // sequence numbers fed to the motion core, in order
  uint32_t lastAccepted = 0;
  bool started = false, waitingReply = false;
  int ignoreOks = 0;
  std::string engineOut;
  int state = plc::kIdle, alarm = 0, errorCode = 0;
  uint32_t errorSeq = 0;
  size_t executedBase = 0;
  double v = 0;
  ModbusSimStats stats;

  static GrblSimConfig PlcMachine(GrblSimConfig c) {
    c.baud = 1e9;  // the PLC's own bus to its motion core: instant
    return c;
  }

  explicit Impl(const ModbusSimConfig& c) : cfg(c), engine(PlcMachine(c.plcMachine), {}) {
    const VfdMap& m = cfg.vfd;
    int lo = 0xFFFF, hi = 0;
    for (int a : {m.controlRegister, m.setPointRegister, m.faultResetRegister, m.statusRegister, m.outputFrequencyRegister,
                  m.outputCurrentRegister, m.faultCodeRegister})
      if (a >= 0) lo = std::min(lo, a), hi = std::max(hi, a);
    vfdBase = lo;
    vfdRegs = modbus_mapping_new_start_address(0, 0, 0, 0, static_cast<unsigned>(lo), static_cast<unsigned>(hi - lo + 1),
                                               static_cast<unsigned>(lo), static_cast<unsigned>(hi - lo + 1));
    plcRegs = modbus_mapping_new_start_address(0, 0, 0, 0, 0, plc::kText + plc::kTextRegisters, 0, plc::kInputRegisters);
    engine.PowerUp(0);
  }
  ~Impl() {
    for (TcpClient& c : clients) CloseClient(c);
    if (rtuCtx) modbus_free(rtuCtx);
    if (vfdRegs) modbus_mapping_free(vfdRegs);
    if (plcRegs) modbus_mapping_free(plcRegs);
    if (listenFd >= 0) ::close(listenFd);
    pty.Close();
  }

  void CloseClient(TcpClient& c) {
    if (c.ctx) modbus_free(c.ctx);
    if (c.fd >= 0) ::close(c.fd);
    c.ctx = nullptr;
    c.fd = -1;
  }

  // ---- the drive ---------------------------------------------------------------------------
  uint16_t& Vreg(uint16_t* table, int address) { return table[address - vfdBase]; }

  void VfdPublish() {
    const VfdMap& m = cfg.vfd;
    auto put = [&](int a, uint16_t val) {
      if (a < 0) return;
      Vreg(vfdRegs->tab_registers, a) = val;
      Vreg(vfdRegs->tab_input_registers, a) = val;
    };
    uint16_t word = 0;
    if (vfd.running) word |= m.runningMask;
    if (vfd.running && vfd.reverse) word |= m.reverseMask;
    if (vfd.fault) word |= m.faultMask;
    put(m.statusRegister, word);
    put(m.outputFrequencyRegister, static_cast<uint16_t>(std::lround(vfd.outputHz / m.outputHzPerCount)));
    const double amps = vfd.outputHz > 0 ? cfg.idleAmps + cfg.ampsPerHz * vfd.outputHz : 0;
    put(m.outputCurrentRegister, static_cast<uint16_t>(std::lround(amps / m.ampsPerCount)));
    put(m.faultCodeRegister, static_cast<uint16_t>(vfd.faultCode));
  }

  void VfdWritten(int address, uint16_t value) {
    const VfdMap& m = cfg.vfd;
    const int resetReg = m.faultResetRegister >= 0 ? m.faultResetRegister : m.controlRegister;
    if (address == resetReg && m.faultResetValue != 0 && value == m.faultResetValue) {
      vfd.fault = false;
      vfd.faultCode = 0;
      return;
    }
    if (address == m.setPointRegister) vfd.setHz = std::min(value * m.hzPerCount, m.maxHz);
    if (address == m.controlRegister) {
      if (value == m.runForward || value == m.runReverse) {
        if (!vfd.fault) {
          vfd.running = true;
          vfd.reverse = value == m.runReverse;
        }
      } else if (value == m.stop) {
        vfd.running = false;
      }
    }
  }

  void VfdTick(double dt) {
    const double target = vfd.running && !vfd.fault ? vfd.setHz : 0;
    const double step = cfg.rampHzPerS * dt;
    if (vfd.outputHz < target) vfd.outputHz = std::min(target, vfd.outputHz + step);
    if (vfd.outputHz > target) vfd.outputHz = std::max(target, vfd.outputHz - step);
  }

  // ---- the PLC job controller ----------------------------------------------------------------
  void PlcTick() {
    engine.AdvanceTo(v);
    engineOut += engine.TakeOutput(v);
    size_t nl;
    while ((nl = engineOut.find('\n')) != std::string::npos) {
      std::string l = engineOut.substr(0, nl);
      engineOut.erase(0, nl + 1);
      if (!l.empty() && l.back() == '\r') l.pop_back();
      if (l == "ok") {
        if (ignoreOks > 0) {
          --ignoreOks;
        } else {
          waitingReply = false;
        }
      } else if (l.rfind("error:", 0) == 0) {
        waitingReply = false;
        state = plc::kErrorState;
        errorCode = std::atoi(l.c_str() + 6);
        errorSeq = fed.empty() ? 0 : fed.back();
        queue.clear();
      } else if (l.rfind("ALARM:", 0) == 0) {
        waitingReply = false;
        state = plc::kAlarmState;
        alarm = std::atoi(l.c_str() + 6);
        queue.clear();
      }
    }
    if (started && state != plc::kErrorState && state != plc::kAlarmState && !waitingReply && !queue.empty() &&
        engine.state() != GrblState::kHold) {
      engine.HostWrite(queue.front().second + "\n", v);
      fed.push_back(queue.front().first);
      queue.pop_front();
      waitingReply = true;
    }
    if (state != plc::kErrorState && state != plc::kAlarmState) {
      const size_t done = engine.executedLines().size() - executedBase;
      if (engine.state() == GrblState::kHold) {
        state = plc::kHeld;
      } else if (!queue.empty() || waitingReply || done < fed.size()) {
        state = plc::kRunning;
      } else {
        state = plc::kIdle;
      }
    }
  }

  void PlcPublish() {
    uint16_t* r = plcRegs->tab_input_registers;
    const size_t done = engine.executedLines().size() - executedBase;
    const uint32_t executing = done < fed.size() ? fed[done] : (fed.empty() ? 0 : fed.back());
    auto put32 = [&](int at, uint32_t x) {
      r[at] = static_cast<uint16_t>(x >> 16);
      r[at + 1] = static_cast<uint16_t>(x & 0xFFFF);
    };
    r[plc::kState] = static_cast<uint16_t>(state);
    r[plc::kAlarm] = static_cast<uint16_t>(alarm);
    put32(plc::kExecuting, executing);
    put32(plc::kAccepted, lastAccepted);
    r[plc::kFree] = static_cast<uint16_t>(std::max(0, cfg.plcQueue - static_cast<int>(queue.size())));
    r[plc::kCapacity] = static_cast<uint16_t>(cfg.plcQueue);
    const toolpath::Point3 p = engine.position();
    put32(plc::kPosX, static_cast<uint32_t>(static_cast<int32_t>(std::lround(p.x * 1000))));
    put32(plc::kPosY, static_cast<uint32_t>(static_cast<int32_t>(std::lround(p.y * 1000))));
    put32(plc::kPosZ, static_cast<uint32_t>(static_cast<int32_t>(std::lround(p.z * 1000))));
    put32(plc::kCompleted, static_cast<uint32_t>(done));
    r[plc::kErrorCode] = static_cast<uint16_t>(errorCode);
    put32(plc::kErrorSeq, errorSeq);
    r[plc::kVersion] = 1;
  }

  void PlcCommand(uint16_t cmd) {
    switch (cmd) {
      case plc::kStart: started = true; break;
      case plc::kHold: engine.HostWrite("!", v); break;
      case plc::kResume: engine.HostWrite("~", v); break;
      case plc::kAbort:
        engine.HostWrite("\x18", v);
        queue.clear();
        started = false;
        waitingReply = false;
        break;
      case plc::kReset:
        engine.HostWrite("\x18$X\n", v);
        ignoreOks = 1;
        queue.clear();
        fed.clear();
        lastAccepted = 0;
        errorCode = 0;
        errorSeq = 0;
        alarm = 0;
        started = false;
        waitingReply = false;
        state = plc::kIdle;
        engine.AdvanceTo(v + 1e-6);
        executedBase = engine.executedLines().size();
        break;
      default: break;
    }
    plcRegs->tab_registers[plc::kCommand] = 0;
  }

  // A write of the mailbox: checked before it is stored. Returns 0 to accept, else the exception.
  int PlcBlockCheck(const uint8_t* pdu, int pduLen, std::pair<uint32_t, std::string>& block) {
    if (pduLen < 6) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    const int addr = Be16(pdu + 1), count = Be16(pdu + 3), bytes = pdu[5];
    if (addr != plc::kSeq || count < 3 || bytes != 2 * count || pduLen < 6 + bytes) return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
    std::vector<uint16_t> regs(static_cast<size_t>(count));
    for (int i = 0; i < count; ++i) regs[static_cast<size_t>(i)] = Be16(pdu + 6 + 2 * i);
    const uint32_t seq = (static_cast<uint32_t>(regs[0]) << 16) | regs[1];
    const int len = regs[2];
    if (len < 1 || len > kPlcBlockChars || (len + 1) / 2 > count - 3) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    if (state == plc::kErrorState || state == plc::kAlarmState) return MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE;
    if (seq != lastAccepted + 1) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    if (static_cast<int>(queue.size()) >= cfg.plcQueue) return MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY;
    std::string text = PlcBlockText(regs.data() + 2, count - 2);
    for (char c : text)
      if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    block = {seq, std::move(text)};
    return 0;
  }

  // ---- requests ---------------------------------------------------------------------------
  void Reply(modbus_t* ctx, const uint8_t* adu, int len, modbus_mapping_t* map) {
    if (modbus_reply(ctx, adu, len, map) >= 0) ++stats.replies;
  }
  void Exception(modbus_t* ctx, const uint8_t* adu, int code) {
    ++stats.exceptions;
    modbus_reply_exception(ctx, adu, static_cast<unsigned>(code));
  }

  void Handle(const uint8_t* adu, int len, int header, modbus_t* ctx, bool tcp) {
    ++stats.requests;
    const int unit = adu[header - 1];
    const uint8_t* pdu = adu + header;
    const int pduLen = len - header - (tcp ? 0 : 2);
    const int fc = pdu[0];
    if (unit != cfg.vfdUnit && unit != cfg.plcUnit) {
      if (tcp) {
        modbus_set_slave(ctx, unit);
        Exception(ctx, adu, MODBUS_EXCEPTION_GATEWAY_TARGET);
      } else {
        ++stats.otherUnitFrames;  // another device's frame on the bus: not ours to answer
      }
      return;
    }
    modbus_set_slave(ctx, unit);
    if (unit == cfg.vfdUnit) {
      if (fc == MODBUS_FC_WRITE_MULTIPLE_REGISTERS && cfg.refuseMultiWrite)
        return Exception(ctx, adu, MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
      VfdPublish();
      Reply(ctx, adu, len, vfdRegs);
      if (fc == MODBUS_FC_WRITE_SINGLE_REGISTER && pduLen >= 5) {
        const int a = Be16(pdu + 1);
        if (a >= vfdBase && a < vfdBase + vfdRegs->nb_registers) VfdWritten(a, Be16(pdu + 3));
      } else if (fc == MODBUS_FC_WRITE_MULTIPLE_REGISTERS && pduLen >= 6) {
        const int a = Be16(pdu + 1), n = Be16(pdu + 3);
        if (a >= vfdBase && a + n <= vfdBase + vfdRegs->nb_registers && pduLen >= 6 + 2 * n)
          for (int i = 0; i < n; ++i) VfdWritten(a + i, Be16(pdu + 6 + 2 * i));
      }
      VfdPublish();
      return;
    }
    // The PLC.
    PlcTick();
    PlcPublish();
    if (fc == MODBUS_FC_WRITE_MULTIPLE_REGISTERS && pduLen >= 3 && Be16(pdu + 1) == plc::kSeq) {
      std::pair<uint32_t, std::string> block;
      const int ex = PlcBlockCheck(pdu, pduLen, block);
      if (ex != 0) {
        if (ex == MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY) ++stats.busyReplies;
        return Exception(ctx, adu, ex);
      }
      Reply(ctx, adu, len, plcRegs);
      lastAccepted = block.first;
      queue.push_back(std::move(block));
      PlcTick();
      return;
    }
    Reply(ctx, adu, len, plcRegs);
    const uint16_t cmd = plcRegs->tab_registers[plc::kCommand];
    if (cmd != 0) PlcCommand(cmd);
    PlcTick();
  }

  // RTU: cut frames out of the byte stream by their function's length and CRC.
  void RtuFrames() {
    while (rtuBuf.size() >= 4) {
      const auto* b = reinterpret_cast<const uint8_t*>(rtuBuf.data());
      const int fc = b[1];
      size_t need = 0;
      if (fc >= 1 && fc <= 6) {
        need = 8;
      } else if (fc == 15 || fc == 16) {
        if (rtuBuf.size() < 7) return;
        need = 9 + static_cast<size_t>(b[6]);
      } else {
        ++stats.badFrames;
        rtuBuf.erase(0, 1);  // not a request we know: resynchronise byte by byte
        continue;
      }
      if (rtuBuf.size() < need) return;
      const uint16_t crc = Crc16(b, need - 2);
      if (b[need - 2] != (crc & 0xFF) || b[need - 1] != (crc >> 8)) {
        ++stats.badFrames;
        rtuBuf.erase(0, 1);
        continue;
      }
      std::string frame = rtuBuf.substr(0, need);
      rtuBuf.erase(0, need);
      Handle(reinterpret_cast<const uint8_t*>(frame.data()), static_cast<int>(frame.size()), 1, rtuCtx, false);
    }
  }

  // TCP: MBAP header (transaction, protocol 0, length, unit) then the PDU.
  bool TcpFrames(TcpClient& c) {
    while (c.buf.size() >= 7) {
      const auto* b = reinterpret_cast<const uint8_t*>(c.buf.data());
      const size_t length = Be16(b + 4);
      if (Be16(b + 2) != 0 || length < 2 || length > 254) return false;  // not Modbus TCP: drop the client
      if (c.buf.size() < 6 + length) return true;
      std::string frame = c.buf.substr(0, 6 + length);
      c.buf.erase(0, 6 + length);
      Handle(reinterpret_cast<const uint8_t*>(frame.data()), static_cast<int>(frame.size()), 7, c.ctx, true);
    }
    return true;
  }
};

ModbusSimServer::ModbusSimServer(const ModbusSimConfig& cfg) : impl_(std::make_unique<Impl>(cfg)) {}
ModbusSimServer::~ModbusSimServer() { Stop(); }

Status ModbusSimServer::ListenTcp(const std::string& host, int port) {
  GBUF_RETURN_IF_ERROR(CheckVfdMap(impl_->cfg.vfd));
  auto fd = ListenOn(host, port);
  if (!fd) return fd.status();
  impl_->listenFd = fd->first;
  port_ = fd->second;
  return {};
}

Status ModbusSimServer::OpenPty(const std::string& linkPath) {
  GBUF_RETURN_IF_ERROR(CheckVfdMap(impl_->cfg.vfd));
  GBUF_RETURN_IF_ERROR(impl_->pty.Open(linkPath));
  impl_->rtu = true;
  // A context only to build and send replies: the server reads the frames itself.
  impl_->rtuCtx = modbus_new_rtu("/dev/null", 19200, 'N', 8, 1);
  if (!impl_->rtuCtx) return Status(ErrorCode::kLinkOpen, "cannot make a Modbus RTU context");
  modbus_set_socket(impl_->rtuCtx, impl_->pty.master);
  ptyPath_ = impl_->pty.slavePath;
  return {};
}

Status ModbusSimServer::OpenDevice(const std::string& path, int baud) {
  GBUF_RETURN_IF_ERROR(CheckVfdMap(impl_->cfg.vfd));
  GBUF_RETURN_IF_ERROR(impl_->pty.OpenDevice(path, baud));
  impl_->rtu = true;
  impl_->rtuCtx = modbus_new_rtu("/dev/null", baud, 'N', 8, 1);
  if (!impl_->rtuCtx) return Status(ErrorCode::kLinkOpen, "cannot make a Modbus RTU context");
  modbus_set_socket(impl_->rtuCtx, impl_->pty.master);
  ptyPath_ = path;
  return {};
}

Status ModbusSimServer::Serve(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& log) {
  Impl& m = *impl_;
  if (m.listenFd < 0 && !m.rtu) return Status(ErrorCode::kInvalidArgument, "the Modbus simulator has neither a port nor a pty");
  auto realLast = Clock::now();
  while (!stop.load()) {
    std::vector<pollfd> fds;
    if (m.listenFd >= 0) fds.push_back({m.listenFd, POLLIN, 0});
    if (m.rtu) fds.push_back({m.pty.master, POLLIN, 0});
    for (const TcpClient& c : m.clients) fds.push_back({c.fd, POLLIN, 0});
    ::poll(fds.data(), fds.size(), 5);
    std::lock_guard<std::mutex> lock(m.mu);
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - realLast).count() * (m.cfg.timeScale > 0 ? m.cfg.timeScale : 1);
    realLast = now;
    m.v += std::min(dt, 0.05 * std::max(1.0, m.cfg.timeScale));
    m.VfdTick(dt);
    m.PlcTick();
    if (m.listenFd >= 0) {
      const int c = ::accept4(m.listenFd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c >= 0) {
        TcpClient tc;
        tc.fd = c;
        tc.ctx = modbus_new_tcp("127.0.0.1", 502);
        modbus_set_socket(tc.ctx, c);
        m.clients.push_back(std::move(tc));
        if (log) log("client connected");
      }
    }
    if (m.rtu) {
      char buf[512];
      ssize_t n;
      bool got = false;
      while ((n = ::read(m.pty.master, buf, sizeof buf)) > 0) {
        m.rtuBuf.append(buf, static_cast<size_t>(n));
        got = true;
      }
      if (got) m.rtuLast = now;
      m.RtuFrames();
      if (!m.rtuBuf.empty() && std::chrono::duration<double>(now - m.rtuLast).count() > kRtuFrameGapS) {
        ++m.stats.badFrames;  // a frame that stopped half-way
        m.rtuBuf.clear();
      }
    }
    for (TcpClient& c : m.clients) {
      char buf[512];
      while (true) {
        const ssize_t n = ::read(c.fd, buf, sizeof buf);
        if (n > 0) {
          c.buf.append(buf, static_cast<size_t>(n));
          continue;
        }
        if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
          m.CloseClient(c);
          if (log) log("client disconnected");
        }
        break;
      }
      if (c.fd >= 0 && !m.TcpFrames(c)) m.CloseClient(c);
    }
    m.clients.erase(std::remove_if(m.clients.begin(), m.clients.end(), [](const TcpClient& c) { return c.fd < 0; }),
                    m.clients.end());
  }
  return {};
}

void ModbusSimServer::Start() {
  impl_->stop = false;
  impl_->thread = std::thread([this] { (void)Serve(impl_->stop); });
}

void ModbusSimServer::Stop() {
  if (impl_->thread.joinable()) {
    impl_->stop = true;
    impl_->thread.join();
  }
}

void ModbusSimServer::SetVfdFault(int code) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->vfd.fault = code != 0;
  impl_->vfd.faultCode = code;
  if (code != 0) impl_->vfd.running = false;
  impl_->VfdPublish();
}

VfdSimState ModbusSimServer::Vfd() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->vfd;
}

std::vector<std::string> ModbusSimServer::PlcExecutedLines() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  const auto& all = impl_->engine.executedLines();
  return std::vector<std::string>(all.begin() + static_cast<std::ptrdiff_t>(std::min(impl_->executedBase, all.size())), all.end());
}

ModbusSimStats ModbusSimServer::Stats() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->stats;
}

}  // namespace machines::sim
