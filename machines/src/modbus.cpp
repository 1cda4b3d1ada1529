#include "machines/modbus.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <modbus/modbus.h>

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {
// "8449 (0x2101)": drive manuals give addresses in hex.
std::string Addr(int a) {
  char b[32];
  std::snprintf(b, sizeof b, "%d (0x%04X)", a, a);
  return b;
}
}  // namespace

const char* ModbusExceptionName(ModbusException e) {
  switch (e) {
    case ModbusException::kNone: return "none";
    case ModbusException::kIllegalFunction: return "illegal function";
    case ModbusException::kIllegalDataAddress: return "illegal data address";
    case ModbusException::kIllegalDataValue: return "illegal data value";
    case ModbusException::kDeviceFailure: return "device failure";
    case ModbusException::kAcknowledge: return "acknowledge (still processing)";
    case ModbusException::kDeviceBusy: return "device busy";
    case ModbusException::kNegativeAcknowledge: return "negative acknowledge";
    case ModbusException::kMemoryParity: return "memory parity error";
    case ModbusException::kGatewayPath: return "gateway path unavailable";
    case ModbusException::kGatewayTarget: return "gateway target failed to respond";
  }
  return "unknown exception";
}

struct ModbusClient::Impl {
  modbus_t* ctx = nullptr;
  bool tcp = false;
  ~Impl() {
    if (ctx) {
      modbus_close(ctx);
      modbus_free(ctx);
    }
  }
};

ModbusClient::~ModbusClient() = default;

gbuf::Expected<std::unique_ptr<ModbusClient>> ModbusClient::Open(const Target& t, const ModbusOptions& opt) {
  std::unique_ptr<ModbusClient> c(new ModbusClient());
  c->impl_ = std::make_unique<Impl>();
  c->opt_ = opt;
  if (opt.unit < 0 || opt.unit > 255 || (t.transport == Transport::kSerial && (opt.unit < 1 || opt.unit > 247)))
    return Status(ErrorCode::kInvalidArgument, "Modbus unit " + std::to_string(opt.unit) + " is out of range (RTU 1..247, TCP 0..255)");
  if (!(opt.responseTimeoutS > 0) || opt.responseTimeoutS > 60 || opt.retries < 0 || opt.retries > 20)
    return Status(ErrorCode::kInvalidArgument, "Modbus timeout must be in (0, 60] s and retries in 0..20");
  if (t.transport == Transport::kTcp) {
    c->impl_->tcp = true;
    c->impl_->ctx = modbus_new_tcp_pi(t.host.c_str(), std::to_string(t.port).c_str());
    c->description_ = "modbus tcp " + t.host + ":" + std::to_string(t.port) + " unit " + std::to_string(opt.unit);
  } else {
    const char parity = t.serial.parity == Parity::kNone ? 'N' : t.serial.parity == Parity::kEven ? 'E' : 'O';
    c->impl_->ctx = modbus_new_rtu(t.path.c_str(), t.serial.baud, parity, t.serial.dataBits, t.serial.stopBits);
    c->description_ = "modbus rtu " + t.path + " " + std::to_string(t.serial.baud) + " " + FrameFormat(t.serial) + " unit " +
                      std::to_string(opt.unit);
  }
  modbus_t* ctx = c->impl_->ctx;
  if (!ctx) return Status(ErrorCode::kLinkOpen, c->description_ + ": " + modbus_strerror(errno));
  const double to = t.transport == Transport::kTcp ? opt.connectTimeoutS : opt.responseTimeoutS;
  modbus_set_response_timeout(ctx, static_cast<uint32_t>(to), static_cast<uint32_t>((to - std::floor(to)) * 1e6));
  // Resynchronise after a garbled frame instead of leaving the next reply out of step.
  modbus_set_error_recovery(ctx, static_cast<modbus_error_recovery_mode>(MODBUS_ERROR_RECOVERY_LINK | MODBUS_ERROR_RECOVERY_PROTOCOL));
  if (modbus_set_slave(ctx, opt.unit) != 0)
    return Status(ErrorCode::kInvalidArgument, c->description_ + ": bad unit: " + modbus_strerror(errno));
  if (modbus_connect(ctx) != 0)
    return Status(ErrorCode::kLinkOpen, c->description_ + ": cannot connect: " + modbus_strerror(errno));
  if (t.transport == Transport::kSerial && opt.rs485 && modbus_rtu_set_serial_mode(ctx, MODBUS_RTU_RS485) != 0)
    return Status(ErrorCode::kLinkOpen, c->description_ + ": the port has no RS-485 mode: " + modbus_strerror(errno));
  const double rt = opt.responseTimeoutS;
  modbus_set_response_timeout(ctx, static_cast<uint32_t>(rt), static_cast<uint32_t>((rt - std::floor(rt)) * 1e6));
  return c;
}

void ModbusClient::SetUnit(int unit) {
  opt_.unit = unit;
  modbus_set_slave(impl_->ctx, unit);
}

int ModbusClient::unit() const { return opt_.unit; }

template <class F>
Status ModbusClient::Request(const std::string& what, F&& call) {
  lastException_ = ModbusException::kNone;
  for (int attempt = 0;; ++attempt) {
    ++requests_;
    if (call() >= 0) return {};
    const int e = errno;
    if (e > MODBUS_ENOBASE && e <= EMBXGTAR) {
      lastException_ = static_cast<ModbusException>(e - MODBUS_ENOBASE);
      return Status(ErrorCode::kModbusException,
                    description_ + ": " + what + ": exception " + std::to_string(e - MODBUS_ENOBASE) + " (" +
                        ModbusExceptionName(lastException_) + ")");
    }
    const bool retryable = e == ETIMEDOUT || e == EMBBADCRC || e == EMBBADDATA || e == EMBBADSLAVE || e == EMBUNKEXC;
    if (retryable && attempt < opt_.retries) {
      ++retriesUsed_;
      modbus_flush(impl_->ctx);
      continue;
    }
    if (e == ETIMEDOUT)
      return Status(ErrorCode::kTimeout, description_ + ": " + what + ": no reply within " +
                                             std::to_string(opt_.responseTimeoutS) + " s (" + std::to_string(attempt + 1) +
                                             " attempts; wrong unit id, baud or wiring?)");
    if (e == EMBBADCRC || e == EMBBADDATA || e == EMBBADSLAVE || e == EMBUNKEXC || e == EMBMDATA)
      return Status(ErrorCode::kProtocol, description_ + ": " + what + ": " + modbus_strerror(e) + " (" +
                                              std::to_string(attempt + 1) + " attempts)");
    return Status(ErrorCode::kLinkLost, description_ + ": " + what + ": " + modbus_strerror(e));
  }
}

gbuf::Expected<std::vector<uint16_t>> ModbusClient::ReadHolding(int address, int count) {
  if (address < 0 || address > 0xFFFF || count < 1 || count > MODBUS_MAX_READ_REGISTERS || address + count > 0x10000)
    return Status(ErrorCode::kInvalidArgument, "read of " + std::to_string(count) + " registers at " + std::to_string(address));
  std::vector<uint16_t> v(static_cast<size_t>(count));
  GBUF_RETURN_IF_ERROR(Request("read holding registers " + Addr(address) + " +" + std::to_string(count),
                               [&] { return modbus_read_registers(impl_->ctx, address, count, v.data()); }));
  return v;
}

gbuf::Expected<std::vector<uint16_t>> ModbusClient::ReadInput(int address, int count) {
  if (address < 0 || address > 0xFFFF || count < 1 || count > MODBUS_MAX_READ_REGISTERS || address + count > 0x10000)
    return Status(ErrorCode::kInvalidArgument, "read of " + std::to_string(count) + " registers at " + std::to_string(address));
  std::vector<uint16_t> v(static_cast<size_t>(count));
  GBUF_RETURN_IF_ERROR(Request("read input registers " + Addr(address) + " +" + std::to_string(count),
                               [&] { return modbus_read_input_registers(impl_->ctx, address, count, v.data()); }));
  return v;
}

Status ModbusClient::WriteRegister(int address, uint16_t value) {
  if (address < 0 || address > 0xFFFF) return Status(ErrorCode::kInvalidArgument, "register address " + std::to_string(address));
  return Request("write register " + Addr(address) + " = " + std::to_string(value),
                 [&] { return modbus_write_register(impl_->ctx, address, value); });
}

Status ModbusClient::WriteRegisters(int address, const std::vector<uint16_t>& values) {
  const int n = static_cast<int>(values.size());
  if (address < 0 || n < 1 || n > MODBUS_MAX_WRITE_REGISTERS || address + n > 0x10000)
    return Status(ErrorCode::kInvalidArgument, "write of " + std::to_string(n) + " registers at " + std::to_string(address));
  return Request("write registers " + Addr(address) + " +" + std::to_string(n),
                 [&] { return modbus_write_registers(impl_->ctx, address, n, values.data()); });
}

}  // namespace machines
