// A Modbus master over RTU (serial, RS-485 adapters, ptys) or TCP, through libmodbus (private:
// no libmodbus type crosses this header).
//
// Addresses are PDU addresses, 0-based, as the protocol carries them ("holding register 40001"
// in a drive manual is address 0; mbpoll's -r is 1-based unless -0). Every request waits at most
// `responseTimeoutS`; a timeout or a garbled reply (CRC) is retried `retries` times and counted.
// A device's exception reply is not retried: it comes back as kModbusException naming the
// function, the address and the exception (illegal function, illegal data address, illegal data
// value, device failure, busy...), with the exception number in exceptionCode().
//
// Threads: one thread at a time per client.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/link.h"

namespace machines {

struct ModbusOptions {
  int unit = 1;                   // slave address (RTU 1..247; TCP unit identifier)
  double responseTimeoutS = 0.5;  // a drive answers within tens of ms; 0.5 s covers 9600 baud and a slow PLC scan
  int retries = 2;                // after a timeout or a CRC error
  double connectTimeoutS = 3.0;   // TCP connect
  bool rs485 = false;             // RTU: ask the driver for RS-485 mode (TIOCSRS485); fails on a pty
};

// Exception numbers of the Modbus application protocol (V1.1b3, section 7).
enum class ModbusException : int {
  kNone = 0,
  kIllegalFunction = 1,
  kIllegalDataAddress = 2,
  kIllegalDataValue = 3,
  kDeviceFailure = 4,
  kAcknowledge = 5,
  kDeviceBusy = 6,
  kNegativeAcknowledge = 7,
  kMemoryParity = 8,
  kGatewayPath = 10,
  kGatewayTarget = 11,
};
const char* ModbusExceptionName(ModbusException e);

class ModbusClient {
 public:
  ~ModbusClient();
  ModbusClient(const ModbusClient&) = delete;
  ModbusClient& operator=(const ModbusClient&) = delete;

  // A modbus or plc target (link.h). kLinkOpen when the port or host cannot be opened.
  static gbuf::Expected<std::unique_ptr<ModbusClient>> Open(const Target& target, const ModbusOptions& opt);

  gbuf::Expected<std::vector<uint16_t>> ReadHolding(int address, int count);  // function 03
  gbuf::Expected<std::vector<uint16_t>> ReadInput(int address, int count);    // function 04
  gbuf::Status WriteRegister(int address, uint16_t value);                    // function 06
  gbuf::Status WriteRegisters(int address, const std::vector<uint16_t>& values);  // function 16

  void SetUnit(int unit);
  int unit() const;
  // The exception of the last failed request (kNone when it failed otherwise or succeeded).
  ModbusException lastException() const { return lastException_; }
  int64_t retries() const { return retriesUsed_; }
  int64_t requests() const { return requests_; }
  std::string Describe() const { return description_; }

 private:
  ModbusClient() = default;
  template <class F>
  gbuf::Status Request(const std::string& what, F&& call);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  ModbusOptions opt_;
  std::string description_;
  ModbusException lastException_ = ModbusException::kNone;
  int64_t retriesUsed_ = 0, requests_ = 0;
};

}  // namespace machines
