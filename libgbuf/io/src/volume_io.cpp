#include "gbuf/volume_io.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "gbuf/file_io.h"
#include "text_cursor.h"

namespace gbuf {

using detail::IEquals;
using detail::ParseDouble;
using detail::ParseInt;
using detail::Quote;

namespace {

// ---------------------------------------------------------------------------------------------
// NRRD header.

// A header field as written: its value (trimmed) and its 1-based line (0: absent).
struct Field {
  std::string_view value;
  int line = 0;
  bool present() const { return line > 0; }
};

struct NrrdHeader {
  Field type, dimension, sizes, encoding, endian, spacings, spaceDirections, spaceOrigin, space,
      spaceDimension, dataFile, lineSkip, byteSkip;
  int endLine = 0;         // the blank line that ends the header (or the last line)
  bool blankLine = false;  // the header ended with a blank line (attached data follows)
  size_t dataOffset = 0;   // first byte after that blank line
  int dataLine = 0;        // line number of that byte
};

// Fields this reader understands but does not need: they describe the samples (labels, units,
// value range) without changing where they lie. Spelled as in the NRRD spec (teem's readers
// also accept the older forms without spaces).
// clang-format off
constexpr std::string_view kIgnoredFields[] = {
    "content",     "number",      "block size",        "blocksize",    "min",
    "max",         "old min",     "oldmin",            "old max",      "oldmax",
    "kinds",       "centers",     "centerings",        "units",        "labels",
    "axis mins",   "axismins",    "axis maxs",         "axismaxs",     "thicknesses",
    "space units", "spaceunits",  "measurement frame", "sample units", "sampleunits"};
// clang-format on

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// Whitespace-separated tokens, where a parenthesised vector "(1, 0, 0)" is one token.
std::vector<std::string_view> Tokens(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    if (i >= s.size()) break;
    const size_t start = i;
    int depth = 0;
    while (i < s.size() && (depth > 0 || (s[i] != ' ' && s[i] != '\t'))) {
      if (s[i] == '(') ++depth;
      if (s[i] == ')') --depth;
      ++i;
    }
    out.push_back(s.substr(start, i - start));
  }
  return out;
}

// "(a,b,c)" -> {a, b, c}. False when it is not a parenthesised list of numbers.
bool ParseVector(std::string_view tok, std::vector<double>& out) {
  out.clear();
  if (tok.size() < 2 || tok.front() != '(' || tok.back() != ')') return false;
  tok = tok.substr(1, tok.size() - 2);
  while (true) {
    const size_t comma = tok.find(',');
    double d;
    if (!ParseDouble(Trim(tok.substr(0, comma)), d)) return false;
    out.push_back(d);
    if (comma == std::string_view::npos) return true;
    tok.remove_prefix(comma + 1);
  }
}

enum class Scalar { kU8, kI8, kU16, kI16, kU32, kI32, kF32, kF64 };

struct TypeName {
  std::string_view name;
  Scalar scalar;
  int bytes;
};

// Every spelling the NRRD spec lists for the types read here.
// clang-format off
constexpr std::array<TypeName, 28> kTypes = {{
    {"uchar", Scalar::kU8, 1},           {"unsigned char", Scalar::kU8, 1},
    {"uint8", Scalar::kU8, 1},           {"uint8_t", Scalar::kU8, 1},
    {"signed char", Scalar::kI8, 1},     {"int8", Scalar::kI8, 1},
    {"int8_t", Scalar::kI8, 1},          {"ushort", Scalar::kU16, 2},
    {"unsigned short", Scalar::kU16, 2}, {"unsigned short int", Scalar::kU16, 2},
    {"uint16", Scalar::kU16, 2},         {"uint16_t", Scalar::kU16, 2},
    {"short", Scalar::kI16, 2},          {"short int", Scalar::kI16, 2},
    {"signed short", Scalar::kI16, 2},   {"signed short int", Scalar::kI16, 2},
    {"int16", Scalar::kI16, 2},          {"int16_t", Scalar::kI16, 2},
    {"uint", Scalar::kU32, 4},           {"unsigned int", Scalar::kU32, 4},
    {"uint32", Scalar::kU32, 4},         {"uint32_t", Scalar::kU32, 4},
    {"int", Scalar::kI32, 4},            {"signed int", Scalar::kI32, 4},
    {"int32", Scalar::kI32, 4},          {"int32_t", Scalar::kI32, 4},
    {"float", Scalar::kF32, 4},          {"double", Scalar::kF64, 8},
}};
// clang-format on

// At most 2^31 − 1 samples (8 GiB of floats): RenderVolume stores cell indices as int32.
constexpr int64_t kMaxSamples = int64_t{2147483647};

Status HeaderError(ErrorCode code, const std::string& path, int line, std::string msg) {
  return Status(code, std::move(msg), SourceLoc{path, line});
}

// Splits the header into fields. Stops at the first blank line (attached data follows) or at
// the end of the file (a detached header without the blank line).
Expected<NrrdHeader> ParseHeader(std::string_view bytes, const std::string& path) {
  NrrdHeader h;
  size_t pos = 0;
  int line = 0;
  auto nextLine = [&](std::string_view& out) {
    if (pos >= bytes.size()) return false;
    const size_t nl = bytes.find('\n', pos);
    const size_t end = nl == std::string_view::npos ? bytes.size() : nl;
    out = bytes.substr(pos, end - pos);
    if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
    pos = nl == std::string_view::npos ? bytes.size() : nl + 1;
    ++line;
    return true;
  };

  std::string_view magic;
  if (!nextLine(magic) || magic.substr(0, 7) != "NRRD000" || magic.size() != 8 || magic[7] < '1' ||
      magic[7] > '9')
    return HeaderError(ErrorCode::kUnknownFormat, path, 1,
                       "magic: the file does not start with 'NRRD000X' (found " +
                           Quote(magic.substr(0, 16)) + ")");
  if (magic[7] > '5')
    return HeaderError(ErrorCode::kUnsupported, path, 1,
                       "magic: NRRD format version " + std::string(1, magic[7]) +
                           " is newer than the versions this reader knows (1 to 5)");

  struct Known {
    std::string_view name;
    Field NrrdHeader::*field;
  };
  const Known known[] = {
      {"type", &NrrdHeader::type},
      {"dimension", &NrrdHeader::dimension},
      {"sizes", &NrrdHeader::sizes},
      {"encoding", &NrrdHeader::encoding},
      {"endian", &NrrdHeader::endian},
      {"spacings", &NrrdHeader::spacings},
      {"space directions", &NrrdHeader::spaceDirections},
      {"space origin", &NrrdHeader::spaceOrigin},
      {"space", &NrrdHeader::space},
      {"space dimension", &NrrdHeader::spaceDimension},
      {"data file", &NrrdHeader::dataFile},
      {"datafile", &NrrdHeader::dataFile},
      {"line skip", &NrrdHeader::lineSkip},
      {"lineskip", &NrrdHeader::lineSkip},
      {"byte skip", &NrrdHeader::byteSkip},
      {"byteskip", &NrrdHeader::byteSkip},
  };

  std::string_view text;
  while (nextLine(text)) {
    if (Trim(text).empty()) {
      h.blankLine = true;
      h.endLine = line;
      h.dataOffset = pos;
      h.dataLine = line + 1;
      return h;
    }
    if (text.front() == '#') continue;
    // "key:=value" (free-form key/value pairs) or "field: value" (a field of the spec).
    const size_t colon = text.find(':');
    if (colon == std::string_view::npos || colon == 0)
      return HeaderError(ErrorCode::kSyntax, path, line,
                         "expected 'field: value' or 'key:=value', found " + Quote(text));
    if (colon + 1 < text.size() && text[colon + 1] == '=') continue;
    if (colon + 1 < text.size() && text[colon + 1] != ' ' && text[colon + 1] != '\t')
      return HeaderError(ErrorCode::kSyntax, path, line,
                         "expected a space after ':' in " + Quote(text));
    const std::string_view name = text.substr(0, colon);
    const std::string_view value = Trim(text.substr(colon + 1));
    bool found = false;
    for (const Known& k : known) {
      if (!IEquals(name, k.name)) continue;
      Field& f = h.*(k.field);
      if (f.present())
        return HeaderError(ErrorCode::kSyntax, path, line,
                           "field `" + std::string(name) + "` given twice (first at line " +
                               std::to_string(f.line) + ")");
      f = Field{value, line};
      found = true;
      break;
    }
    if (found) continue;
    for (std::string_view ign : kIgnoredFields) found = found || IEquals(name, ign);
    if (!found)
      return HeaderError(ErrorCode::kSyntax, path, line,
                         "unknown field `" + std::string(name) + "`");
  }
  h.endLine = line;
  h.dataOffset = bytes.size();
  h.dataLine = line + 1;
  return h;
}

// The lattice of the file: sizes, type and where file axis a lies in the world. Axis a runs
// along world axis worldAxis[a] (a permutation), spacing |step[a]| mm, reversed when
// step[a] < 0; `origin` is the position of file sample (0, 0, 0).
struct Layout {
  std::array<int, 3> n{};
  TypeName type{};
  bool gzip = false;
  bool bigEndian = false;
  std::array<int, 3> worldAxis{0, 1, 2};
  std::array<double, 3> step{1, 1, 1};
  Eigen::Vector3d origin{0, 0, 0};
  int64_t lineSkip = 0, byteSkip = 0;
};

Status Missing(const std::string& path, const NrrdHeader& h, std::string_view field) {
  return HeaderError(ErrorCode::kSyntax, path, h.endLine,
                     "the header ends without the required field `" + std::string(field) + "`");
}

// Spaces of three dimensions (the world frame is the file's space frame as written: no
// LPS -> RAS flip, the part keeps the coordinates the scanner gave it).
bool IsSpace3(std::string_view s) {
  for (std::string_view k :
       {"right-anterior-superior", "ras", "left-anterior-superior", "las",
        "left-posterior-superior", "lps", "scanner-xyz", "3d-right-handed", "3d-left-handed"})
    if (IEquals(s, k)) return true;
  return false;
}
bool IsSpaceWithTime(std::string_view s) {
  for (std::string_view k : {"right-anterior-superior-time", "rast", "left-anterior-superior-time",
                             "last", "left-posterior-superior-time", "lpst", "scanner-xyz-time",
                             "3d-right-handed-time", "3d-left-handed-time"})
    if (IEquals(s, k)) return true;
  return false;
}

Expected<Layout> CheckHeader(const NrrdHeader& h, const std::string& path) {
  Layout L;
  // type
  if (!h.type.present()) return Missing(path, h, "type");
  bool typeFound = false;
  for (const TypeName& t : kTypes)
    if (IEquals(h.type.value, t.name)) {
      L.type = t;
      typeFound = true;
    }
  if (!typeFound)
    return HeaderError(ErrorCode::kUnsupported, path, h.type.line,
                       "field `type`: " + Quote(h.type.value) +
                           " is not a type this reader supports (8, 16 or 32-bit integers, "
                           "float, double)");

  // dimension, sizes
  if (!h.dimension.present()) return Missing(path, h, "dimension");
  int64_t dim = 0;
  if (!ParseInt(h.dimension.value, dim))
    return HeaderError(ErrorCode::kSyntax, path, h.dimension.line,
                       "field `dimension`: expected an integer, found " + Quote(h.dimension.value));
  if (dim != 3)
    return HeaderError(
        ErrorCode::kUnsupported, path, h.dimension.line,
        "field `dimension`: volumes must have 3 axes, this file has " + std::to_string(dim));
  if (!h.sizes.present()) return Missing(path, h, "sizes");
  const std::vector<std::string_view> sz = Tokens(h.sizes.value);
  if (sz.size() != 3)
    return HeaderError(
        ErrorCode::kSyntax, path, h.sizes.line,
        "field `sizes`: expected 3 sizes (dimension 3), found " + std::to_string(sz.size()));
  int64_t total = 1;
  for (int a = 0; a < 3; ++a) {
    int64_t n = 0;
    if (!ParseInt(sz[static_cast<size_t>(a)], n) || n < 1)
      return HeaderError(ErrorCode::kSyntax, path, h.sizes.line,
                         "field `sizes`: size " + std::to_string(a + 1) +
                             " must be a positive integer, found " +
                             Quote(sz[static_cast<size_t>(a)]));
    if (n > kMaxSamples / total)
      return HeaderError(ErrorCode::kTooLarge, path, h.sizes.line,
                         "field `sizes`: " + std::string(h.sizes.value) + " exceeds " +
                             std::to_string(kMaxSamples) + " samples");
    total *= n;
    L.n[static_cast<size_t>(a)] = static_cast<int>(n);
  }

  // encoding, endian
  if (!h.encoding.present()) return Missing(path, h, "encoding");
  if (IEquals(h.encoding.value, "gzip") || IEquals(h.encoding.value, "gz")) {
    L.gzip = true;
  } else if (!IEquals(h.encoding.value, "raw")) {
    // ascii, hex, bzip2 and (teem 2) zstd are valid NRRD, but not read here.
    return HeaderError(
        ErrorCode::kUnsupported, path, h.encoding.line,
        "field `encoding`: " + Quote(h.encoding.value) + " is not supported (raw or gzip)");
  }
  if (L.type.bytes > 1) {
    if (!h.endian.present()) return Missing(path, h, "endian");
    if (IEquals(h.endian.value, "big")) {
      L.bigEndian = true;
    } else if (!IEquals(h.endian.value, "little")) {
      return HeaderError(
          ErrorCode::kSyntax, path, h.endian.line,
          "field `endian`: expected 'little' or 'big', found " + Quote(h.endian.value));
    }
  }

  // space, space dimension
  if (h.space.present()) {
    if (IsSpaceWithTime(h.space.value))
      return HeaderError(ErrorCode::kUnsupported, path, h.space.line,
                         "field `space`: " + Quote(h.space.value) +
                             " has 4 dimensions (space and time); volumes need 3");
    if (!IsSpace3(h.space.value))
      return HeaderError(ErrorCode::kSyntax, path, h.space.line,
                         "field `space`: unknown space " + Quote(h.space.value));
  }
  if (h.spaceDimension.present()) {
    int64_t sd = 0;
    if (!ParseInt(h.spaceDimension.value, sd))
      return HeaderError(
          ErrorCode::kSyntax, path, h.spaceDimension.line,
          "field `space dimension`: expected an integer, found " + Quote(h.spaceDimension.value));
    if (sd != 3)
      return HeaderError(ErrorCode::kUnsupported, path, h.spaceDimension.line,
                         "field `space dimension`: " + std::to_string(sd) +
                             " (volumes need a 3-dimensional space)");
  }

  // spacings or space directions: the world axis, spacing and direction of each file axis.
  if (h.spacings.present() && h.spaceDirections.present())
    return HeaderError(ErrorCode::kSyntax, path, h.spaceDirections.line,
                       "field `space directions`: the header also gives `spacings` (line " +
                           std::to_string(h.spacings.line) + "); use one of them");
  if (h.spacings.present()) {
    const std::vector<std::string_view> t = Tokens(h.spacings.value);
    if (t.size() != 3)
      return HeaderError(ErrorCode::kSyntax, path, h.spacings.line,
                         "field `spacings`: expected 3 values, found " + std::to_string(t.size()));
    for (size_t a = 0; a < 3; ++a) {
      double s = 0;
      if (!ParseDouble(t[a], s))
        return HeaderError(ErrorCode::kSyntax, path, h.spacings.line,
                           "field `spacings`: not a number: " + Quote(t[a]));
      if (!std::isfinite(s))
        return HeaderError(ErrorCode::kNonFinite, path, h.spacings.line,
                           "field `spacings`: spacing " + std::to_string(a + 1) +
                               " is not finite (a volume part needs every spacing)");
      if (s == 0)
        return HeaderError(ErrorCode::kInvalidArgument, path, h.spacings.line,
                           "field `spacings`: spacing " + std::to_string(a + 1) + " is 0");
      L.step[a] = s;
    }
  }
  if (h.spaceDirections.present()) {
    const std::vector<std::string_view> t = Tokens(h.spaceDirections.value);
    if (t.size() != 3)
      return HeaderError(
          ErrorCode::kSyntax, path, h.spaceDirections.line,
          "field `space directions`: expected 3 vectors, found " + std::to_string(t.size()));
    std::array<bool, 3> used{};
    std::vector<double> d;
    for (size_t a = 0; a < 3; ++a) {
      if (IEquals(t[a], "none"))
        return HeaderError(ErrorCode::kUnsupported, path, h.spaceDirections.line,
                           "field `space directions`: axis " + std::to_string(a + 1) +
                               " is not spatial ('none'); volumes need 3 spatial axes");
      if (!ParseVector(t[a], d) || d.size() != 3)
        return HeaderError(
            ErrorCode::kSyntax, path, h.spaceDirections.line,
            "field `space directions`: expected a vector '(x,y,z)', found " + Quote(t[a]));
      int axis = -1, nonZero = 0;
      for (int w = 0; w < 3; ++w) {
        if (!std::isfinite(d[static_cast<size_t>(w)]))
          return HeaderError(
              ErrorCode::kNonFinite, path, h.spaceDirections.line,
              "field `space directions`: vector " + std::to_string(a + 1) + " is not finite");
        if (d[static_cast<size_t>(w)] != 0) {
          axis = w;
          ++nonZero;
        }
      }
      if (nonZero != 1 || used[static_cast<size_t>(axis)])
        return HeaderError(ErrorCode::kUnsupported, path, h.spaceDirections.line,
                           "field `space directions`: " + std::string(h.spaceDirections.value) +
                               " is not axis-aligned (oblique or sheared lattices are not "
                               "supported; each axis must run along a different world axis)");
      used[static_cast<size_t>(axis)] = true;
      L.worldAxis[a] = axis;
      L.step[a] = d[static_cast<size_t>(axis)];
    }
  }

  // space origin
  if (h.spaceOrigin.present()) {
    std::vector<double> o;
    if (!ParseVector(h.spaceOrigin.value, o) || o.size() != 3)
      return HeaderError(
          ErrorCode::kSyntax, path, h.spaceOrigin.line,
          "field `space origin`: expected '(x,y,z)', found " + Quote(h.spaceOrigin.value));
    L.origin = Eigen::Vector3d(o[0], o[1], o[2]);
    if (!L.origin.allFinite())
      return HeaderError(ErrorCode::kNonFinite, path, h.spaceOrigin.line,
                         "field `space origin`: not finite");
  }

  // line skip, byte skip (detached data written after some header of its own)
  if (h.lineSkip.present() && (!ParseInt(h.lineSkip.value, L.lineSkip) || L.lineSkip < 0))
    return HeaderError(
        ErrorCode::kSyntax, path, h.lineSkip.line,
        "field `line skip`: expected an integer ≥ 0, found " + Quote(h.lineSkip.value));
  if (h.byteSkip.present()) {
    if (!ParseInt(h.byteSkip.value, L.byteSkip) || L.byteSkip < -1)
      return HeaderError(
          ErrorCode::kSyntax, path, h.byteSkip.line,
          "field `byte skip`: expected an integer ≥ -1, found " + Quote(h.byteSkip.value));
    if (L.gzip && L.byteSkip != 0)
      return HeaderError(ErrorCode::kUnsupported, path, h.byteSkip.line,
                         "field `byte skip`: only supported with raw encoding");
  }
  return L;
}

// Inflates a gzip (or zlib) stream into exactly `expected` bytes.
Status Inflate(std::string_view in, size_t expected, std::string& out, const SourceLoc& loc,
               const std::string& what) {
  // Deflate expands at most ~1032:1: a header asking for more than that from this stream cannot
  // be satisfied, and allocating it first would let a few bytes claim gigabytes.
  if (expected / 1032 > in.size() + 1024)
    return Status(ErrorCode::kTruncated,
                  what + ": the header's sizes need " + std::to_string(expected) + " bytes, more than " +
                      std::to_string(in.size()) + " gzip bytes can hold",
                  loc);
  z_stream zs{};
  if (inflateInit2(&zs, 15 + 32) != Z_OK)  // 15: 32 KiB window; +32: gzip or zlib header
    return Status(ErrorCode::kFileRead, "zlib cannot start", loc);
  out.assign(expected, '\0');
  constexpr size_t kChunk = size_t{1} << 30;  // zlib counts in 32-bit uInt
  size_t inPos = 0, outPos = 0;
  unsigned char scratch[64];
  bool longer = false;
  int rc = Z_OK;
  while (true) {
    if (zs.avail_in == 0 && inPos < in.size()) {
      const size_t n = std::min(kChunk, in.size() - inPos);
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + inPos));
      zs.avail_in = static_cast<uInt>(n);
      inPos += n;
    }
    // Past the expected size, inflate into a scratch buffer: any output there means the
    // stream is longer than the header says.
    const bool past = outPos >= expected;
    if (past) {
      zs.next_out = scratch;
      zs.avail_out = sizeof scratch;
    } else {
      zs.next_out = reinterpret_cast<Bytef*>(out.data() + outPos);
      zs.avail_out = static_cast<uInt>(std::min(kChunk, expected - outPos));
    }
    const uInt before = zs.avail_out;
    rc = inflate(&zs, Z_NO_FLUSH);
    const size_t produced = before - zs.avail_out;
    if (past && produced > 0) {
      longer = true;
      break;
    }
    outPos += produced;
    if (rc == Z_STREAM_END) break;
    if (rc == Z_BUF_ERROR && zs.avail_in == 0 && inPos >= in.size()) break;  // input ended
    if (rc != Z_OK && rc != Z_BUF_ERROR) break;  // corrupt data, dictionary, memory
  }
  const std::string zmsg = zs.msg ? zs.msg : "";
  inflateEnd(&zs);
  if (longer)
    return Status(ErrorCode::kTruncated,
                  "data: the gzip stream of " + what + " inflates to more than the " +
                      std::to_string(expected) + " bytes the header's `sizes` and `type` give",
                  loc);
  if (rc != Z_STREAM_END && rc != Z_OK && rc != Z_BUF_ERROR)
    return Status(ErrorCode::kFileRead,
                  "data: the gzip stream of " + what + " is corrupt (zlib: " + zmsg + ")", loc);
  if (outPos < expected)
    return Status(ErrorCode::kTruncated,
                  "data: the gzip stream of " + what + " inflates to " + std::to_string(outPos) +
                      " bytes, but the header's `sizes` and `type` need " +
                      std::to_string(expected),
                  loc);
  if (rc != Z_STREAM_END)  // every sample is there, but the stream (and its CRC) is cut
    return Status(ErrorCode::kTruncated,
                  "data: the gzip stream of " + what + " ends before its end marker and CRC", loc);
  // Bytes after the end of the gzip stream (a second member, padding) are ignored.
  return {};
}

template <class T>
T Load(const unsigned char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

double LoadScalar(const unsigned char* p, Scalar s, bool swap) {
  switch (s) {
    case Scalar::kU8:
      return *p;
    case Scalar::kI8:
      return static_cast<signed char>(*p);
    case Scalar::kU16:
      return Load<uint16_t>(p, swap);
    case Scalar::kI16:
      return Load<int16_t>(p, swap);
    case Scalar::kU32:
      return Load<uint32_t>(p, swap);
    case Scalar::kI32:
      return Load<int32_t>(p, swap);
    case Scalar::kF32:
      return Load<float>(p, swap);
    case Scalar::kF64:
      return Load<double>(p, swap);
  }
  return 0;
}

std::string FormatDouble(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest form that reads back
  return std::string(buf, r.ptr);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// NRRD

Expected<Volume> ReadNrrd(const std::string& path) {
  Expected<std::string> file = ReadFileBytes(path);
  if (!file) return file.status();
  const std::string_view bytes = *file;
  if (bytes.empty())
    return Status(ErrorCode::kEmptyFile, "the file is empty (expected an NRRD header)",
                  SourceLoc{path});
  Expected<NrrdHeader> header = ParseHeader(bytes, path);
  if (!header) return header.status();
  const NrrdHeader& h = *header;
  Expected<Layout> layout = CheckHeader(h, path);
  if (!layout) return layout.status();
  const Layout& L = *layout;

  // The data: after the blank line, or in the `data file` (relative to the header's folder).
  std::string detached;
  std::string_view data;
  std::string what = "the data attached to " + path;
  SourceLoc dataLoc{path, h.dataLine};
  if (h.dataFile.present()) {
    const std::string_view name = h.dataFile.value;
    if (IEquals(name.substr(0, 4), "LIST") ||
        (name.find('%') != std::string_view::npos && Tokens(name).size() > 1))
      return HeaderError(ErrorCode::kUnsupported, path, h.dataFile.line,
                         "field `data file`: data split over several files is not supported");
    if (name.empty())
      return HeaderError(ErrorCode::kSyntax, path, h.dataFile.line,
                         "field `data file`: no file name");
    std::filesystem::path dp{std::string(name)};
    if (dp.is_relative()) dp = std::filesystem::path(path).parent_path() / dp;
    Expected<std::string> d = ReadFileBytes(dp.string());
    if (!d)
      return HeaderError(d.status().code(), path, h.dataFile.line,
                         "field `data file`: " + dp.string() + ": " + d.status().message());
    detached = std::move(*d);
    data = detached;
    what = dp.string();
    dataLoc = SourceLoc{path, h.dataFile.line};
  } else {
    if (!h.blankLine)
      return HeaderError(ErrorCode::kTruncated, path, h.endLine,
                         "data: the header has no `data file` and no blank line after it, so "
                         "the file holds no data");
    data = bytes.substr(h.dataOffset);
  }
  for (int64_t s = 0; s < L.lineSkip; ++s) {
    const size_t nl = data.find('\n');
    if (nl == std::string_view::npos)
      return HeaderError(ErrorCode::kTruncated, path, h.lineSkip.line,
                         "field `line skip`: " + what + " has fewer than " +
                             std::to_string(L.lineSkip) + " lines");
    data.remove_prefix(nl + 1);
  }

  const int64_t total = static_cast<int64_t>(L.n[0]) * L.n[1] * L.n[2];
  const size_t need = static_cast<size_t>(total) * static_cast<size_t>(L.type.bytes);
  const std::string sizeText = "`sizes` " + std::string(h.sizes.value) + " of `type` " +
                               std::string(h.type.value) + " (" + std::to_string(L.type.bytes) +
                               " bytes, line " + std::to_string(h.type.line) + ") need " +
                               std::to_string(need) + " bytes";
  std::string inflated;
  if (L.gzip) {
    GBUF_RETURN_IF_ERROR(Inflate(data, need, inflated, SourceLoc{path, h.sizes.line}, what));
    data = inflated;
  } else {
    if (L.byteSkip == -1) {  // the data are the last bytes of the file
      if (data.size() >= need) data.remove_prefix(data.size() - need);
    } else if (L.byteSkip > 0) {
      data.remove_prefix(std::min(data.size(), static_cast<size_t>(L.byteSkip)));
    }
    if (data.size() != need)
      return HeaderError(
          ErrorCode::kTruncated, path, h.sizes.line,
          "data: " + what + " holds " + std::to_string(data.size()) + " bytes, " + sizeText);
  }

  // The world lattice: x fastest. File axis a runs along world axis worldAxis[a]; a negative
  // step reverses it, so the world sample 0 is the file's last one along that axis.
  Volume v;
  v.source = path;
  std::array<int, 3> wn{};
  Eigen::Vector3d spacing, origin = L.origin;
  for (int a = 0; a < 3; ++a) {
    const int w = L.worldAxis[static_cast<size_t>(a)];
    wn[static_cast<size_t>(w)] = L.n[static_cast<size_t>(a)];
    spacing[w] = std::fabs(L.step[static_cast<size_t>(a)]);
    if (L.step[static_cast<size_t>(a)] < 0)
      origin[w] += L.step[static_cast<size_t>(a)] * (L.n[static_cast<size_t>(a)] - 1);
  }
  v.nx = wn[0];
  v.ny = wn[1];
  v.nz = wn[2];
  v.spacing = spacing;
  v.origin = origin;
  v.values.resize(static_cast<size_t>(total));

  const std::array<int64_t, 3> worldStride = {1, v.nx, static_cast<int64_t>(v.nx) * v.ny};
  std::array<int64_t, 3> stride{}, start{};  // per file axis: world step and world offset of 0
  for (size_t a = 0; a < 3; ++a) {
    const int64_t ws = worldStride[static_cast<size_t>(L.worldAxis[a])];
    stride[a] = L.step[a] < 0 ? -ws : ws;
    start[a] = L.step[a] < 0 ? ws * (L.n[a] - 1) : 0;
  }
  const bool swap = L.type.bytes > 1 && L.bigEndian != (std::endian::native == std::endian::big);
  const auto* src = reinterpret_cast<const unsigned char*>(data.data());
  for (int c = 0; c < L.n[2]; ++c)
    for (int b = 0; b < L.n[1]; ++b) {
      int64_t dst = start[0] + start[1] + b * stride[1] + start[2] + c * stride[2];
      for (int a = 0; a < L.n[0]; ++a, dst += stride[0], src += L.type.bytes) {
        const double d = LoadScalar(src, L.type.scalar, swap);
        if (!std::isfinite(d) || std::fabs(d) > std::numeric_limits<float>::max()) {
          const std::string why = std::isnan(d)   ? "NaN"
                                  : std::isinf(d) ? "infinite"
                                                  : FormatDouble(d) + ", beyond float range";
          return Status(ErrorCode::kNonFinite,
                        "data: sample (" + std::to_string(a) + ", " + std::to_string(b) + ", " +
                            std::to_string(c) + ") of " + what + " is " + why,
                        dataLoc);
        }
        // Integers above 2^24 round to the nearest float.
        v.values[static_cast<size_t>(dst)] = static_cast<float>(d);
      }
    }
  return v;
}

Status WriteNrrd(const Volume& v, const std::string& path, bool gzip) {
  if (!ValidLattice(v))
    return Status(ErrorCode::kInvalidArgument,
                  "volume of " + std::to_string(v.nx) + " x " + std::to_string(v.ny) + " x " +
                      std::to_string(v.nz) + " samples holds " + std::to_string(v.values.size()) +
                      " values",
                  SourceLoc{path});
  if (!v.origin.allFinite() || !v.spacing.allFinite())
    return Status(ErrorCode::kNonFinite, "volume origin or spacing is not finite", SourceLoc{path});
  if (!(v.spacing.minCoeff() > 0))
    return Status(ErrorCode::kInvalidArgument, "volume spacing must be > 0", SourceLoc{path});
  for (size_t s = 0; s < v.values.size(); ++s)
    if (!std::isfinite(v.values[s]))
      return Status(ErrorCode::kNonFinite,
                    "volume sample " + std::to_string(s) + " is not finite (readers reject it)",
                    SourceLoc{path});

  // Version 4: the first with `space`, `space directions` and `space origin`. Numbers in their
  // shortest round-trip form, so spacing and origin read back bit for bit.
  const Eigen::Vector3d& s = v.spacing;
  const Eigen::Vector3d& o = v.origin;
  std::string out = "NRRD0004\n# gbcam volume part\ntype: float\ndimension: 3\n";
  out += "space: 3D-right-handed\n";
  out += "sizes: " + std::to_string(v.nx) + " " + std::to_string(v.ny) + " " +
         std::to_string(v.nz) + "\n";
  out += "space directions: (" + FormatDouble(s.x()) + ",0,0) (0," + FormatDouble(s.y()) +
         ",0) (0,0," + FormatDouble(s.z()) + ")\n";
  out += "space origin: (" + FormatDouble(o.x()) + "," + FormatDouble(o.y()) + "," +
         FormatDouble(o.z()) + ")\n";
  out += std::endian::native == std::endian::big ? "endian: big\n" : "endian: little\n";
  out += gzip ? "encoding: gzip\n\n" : "encoding: raw\n\n";

  const std::string_view raw(reinterpret_cast<const char*>(v.values.data()),
                             v.values.size() * sizeof(float));
  if (!gzip) {
    out += raw;
    return WriteFileAtomic(path, out);
  }
  z_stream zs{};
  // 15 + 16: 32 KiB window with a gzip wrapper (what teem writes for `encoding: gzip`).
  if (deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    return Status(ErrorCode::kFileWrite, "zlib cannot start", SourceLoc{path});
  constexpr size_t kChunk = size_t{1} << 30;  // zlib counts in 32-bit uInt
  size_t inPos = 0;
  unsigned char buf[1 << 16];
  int rc = Z_OK;
  do {
    if (zs.avail_in == 0 && inPos < raw.size()) {
      const size_t n = std::min(kChunk, raw.size() - inPos);
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(raw.data() + inPos));
      zs.avail_in = static_cast<uInt>(n);
      inPos += n;
    }
    const int flush = inPos >= raw.size() ? Z_FINISH : Z_NO_FLUSH;
    zs.next_out = buf;
    zs.avail_out = sizeof buf;
    rc = deflate(&zs, flush);
    out.append(reinterpret_cast<const char*>(buf), sizeof buf - zs.avail_out);
  } while (rc == Z_OK || rc == Z_BUF_ERROR);
  deflateEnd(&zs);
  if (rc != Z_STREAM_END)
    return Status(ErrorCode::kFileWrite, "zlib failed to compress the samples", SourceLoc{path});
  return WriteFileAtomic(path, out);
}

}  // namespace gbuf
