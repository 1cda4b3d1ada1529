// Status, error codes and Expected<T>: how every gbcam library reports bad input.
//
// Contract: library functions never exit and never throw across their API. A function that can
// fail on input returns Status (or Expected<T>); on failure it returns no partial result. Codes
// are stable numbers: never renumber one, only add. `gbcam errors` prints this table.
#pragma once

#include <cassert>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

#include "gbuf/base/source_loc.h"

namespace gbuf {

// Stable error codes. The number is part of the interface (scripts match on it).
#define GBUF_ERROR_CODES(X)                                                        \
  X(kOk, 0, "no error")                                                            \
  X(kFileOpen, 1, "file cannot be opened")                                         \
  X(kFileRead, 2, "file cannot be read")                                           \
  X(kFileWrite, 3, "file cannot be written")                                       \
  X(kEmptyFile, 4, "file is empty")                                                \
  X(kUnknownFormat, 5, "file format not recognised from its extension or content") \
  X(kSyntax, 6, "text file does not follow the format's grammar")                  \
  X(kTruncated, 7, "binary file is shorter or longer than its header says")        \
  X(kNonFinite, 8, "a coordinate or value is NaN or infinite")                     \
  X(kNoTriangles, 9, "the mesh has no triangle")                                   \
  X(kAmbiguousHeader, 10, "STL starts with 'solid' but is neither valid ASCII nor binary") \
  X(kBadIndex, 11, "a face refers to a vertex that does not exist")                \
  X(kBadFace, 12, "a face has fewer than 3 vertices, or an STL facet not exactly 3") \
  X(kInvalidArgument, 13, "a parameter is out of its valid range")                 \
  X(kUnknownTool, 14, "a tool specification cannot be parsed")                     \
  X(kEmptyRegion, 15, "the requested region or grid holds no sample")              \
  X(kTooLarge, 16, "the request needs more memory or samples than allowed")        \
  X(kUnsupported, 17, "the input uses a feature this version does not support")    \
  X(kMachineLimit, 18, "a move leaves the machine's travel or exceeds its limits")        \
  X(kGcodeSyntax, 19, "G-code: a character or number that is not valid here")              \
  X(kGcodeRepeatedWord, 20, "G-code: the same word twice in one block")                   \
  X(kGcodeModalConflict, 21, "G-code: two words of one modal group in one block")         \
  X(kGcodeUnsupported, 22, "G-code: a G/M code or word this reader does not execute")     \
  X(kGcodeNoFeed, 23, "G-code: a feed move with no feed rate set")                        \
  X(kGcodeArcRadius, 24, "G-code: arc radius to the end differs from radius to the start") \
  X(kGcodeArcGeometry, 25, "G-code: an arc that cannot be built (no centre, R too small)") \
  X(kGcodeMissingWord, 26, "G-code: a word the command needs is missing")                 \
  X(kGcodeBadValue, 27, "G-code: a value out of range (negative feed, fractional tool...)") \
  X(kGcodeAxesWithoutMotion, 28, "G-code: axis words with no motion mode to use them")   \
  X(kGcodeUnusedWord, 29, "G-code: a word no command of its block uses")                 \
  X(kOutOfRange, 30, "a coordinate beyond the supported range (±1e12 mm)")               \
  X(kLinkOpen, 31, "a link to a controller or device cannot be opened or configured")    \
  X(kTimeout, 32, "a controller or device did not answer within its time limit")          \
  X(kLinkLost, 33, "the link to a controller or device was closed or lost")               \
  X(kControllerError, 34, "the controller refused a line (grbl error:N)")                 \
  X(kControllerAlarm, 35, "the controller raised an alarm and stopped")                   \
  X(kProtocol, 36, "a peer answered what its protocol does not allow")                    \
  X(kModbusException, 37, "a Modbus device answered with an exception")                   \
  X(kDeviceFault, 38, "a device reports a fault (a drive trip, a controller in error)")   \
  X(kCancelled, 39, "stopped by the user")

enum class ErrorCode : int {
#define GBUF_X(name, num, text) name = num,
  GBUF_ERROR_CODES(GBUF_X)
#undef GBUF_X
};

// Symbolic name in snake case ("kNoTriangles" -> "no_triangles") for messages and JSON.
inline std::string ErrorCodeName(ErrorCode c) {
  std::string_view camel = "kUnknown";
  switch (c) {
#define GBUF_X(name, num, text) \
  case ErrorCode::name:         \
    camel = #name;              \
    break;
    GBUF_ERROR_CODES(GBUF_X)
#undef GBUF_X
  }
  std::string out;
  for (size_t i = 1; i < camel.size(); ++i) {
    const char ch = camel[i];
    if (ch >= 'A' && ch <= 'Z') {
      if (i > 1) out += '_';
      out += static_cast<char>(ch - 'A' + 'a');
    } else {
      out += ch;
    }
  }
  return out;
}

constexpr std::string_view ErrorCodeText(ErrorCode c) {
  switch (c) {
#define GBUF_X(name, num, text) \
  case ErrorCode::name:         \
    return text;
    GBUF_ERROR_CODES(GBUF_X)
#undef GBUF_X
  }
  return "unknown error";
}

class Status {
 public:
  Status() = default;  // OK
  Status(ErrorCode code, std::string message, SourceLoc loc = {})
      : code_(code), message_(std::move(message)), loc_(std::move(loc)) {}

  static Status Ok() { return {}; }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  const SourceLoc& loc() const { return loc_; }

  // Structured context, so callers never parse it out of the message: the index of the
  // toolpath move (−1: none) and of the operation (−1: none) the error is about.
  int64_t move() const { return move_; }
  int32_t operation() const { return operation_; }
  Status& SetMove(int64_t move) & { move_ = move; return *this; }
  Status&& SetMove(int64_t move) && { move_ = move; return std::move(*this); }
  Status& SetOperation(int32_t op) & { operation_ = op; return *this; }
  Status&& SetOperation(int32_t op) && { operation_ = op; return std::move(*this); }
  Status& SetLoc(SourceLoc loc) & { loc_ = std::move(loc); return *this; }

  // "file:line:col: error E7 (truncated): message" — one line, for terminals and logs.
  std::string ToString() const {
    if (ok()) return "ok";
    std::string s;
    if (!loc_.empty()) s += loc_.ToString() + ": ";
    s += "error E" + std::to_string(static_cast<int>(code_)) + " (";
    s += ErrorCodeName(code_);
    s += "): " + message_;
    return s;
  }

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
  SourceLoc loc_;
  int64_t move_ = -1;
  int32_t operation_ = -1;
};

// A value or the Status that explains why there is none. Never both.
template <class T>
class Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Expected(Status status) : v_(std::move(status)) {  // NOLINT
    assert(!std::get<Status>(v_).ok() && "Expected built from an OK status holds no value");
  }

  bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }

  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(v_);
  }
  T& value() & {
    assert(ok());
    return std::get<T>(v_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<T>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(v_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> v_;
};

// The one propagation macro: return the Status of `expr` if it is not OK.
#define GBUF_RETURN_IF_ERROR(expr)            \
  do {                                        \
    ::gbuf::Status gbuf_status_ = (expr);     \
    if (!gbuf_status_.ok()) return gbuf_status_; \
  } while (0)

}  // namespace gbuf
