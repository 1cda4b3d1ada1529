#include "gbuf/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>

#include "gbuf/file_io.h"
#include "text_cursor.h"

namespace gbuf {

using detail::IEquals;
using detail::ParseDouble;
using detail::ParseInt;
using detail::Quote;
using detail::TextCursor;
using detail::Token;

namespace {

std::string Lower(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return s;
}

MeshFormat FormatFromExtension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos) return MeshFormat::kAuto;
  const std::string ext = Lower(path.substr(dot + 1));
  if (ext == "stl") return MeshFormat::kStl;
  if (ext == "obj") return MeshFormat::kObj;
  if (ext == "off") return MeshFormat::kOff;
  if (ext == "ply") return MeshFormat::kPly;
  return MeshFormat::kAuto;
}

uint32_t ReadU32(const char* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap32(v);
  return v;
}

// Text with a UTF-8 byte-order mark: the mark is not part of the content.
std::string_view StripBom(std::string_view data) {
  if (data.substr(0, 3) == "\xEF\xBB\xBF") data.remove_prefix(3);
  return data;
}

bool StartsWithWord(std::string_view data, std::string_view word) {
  size_t i = 0;
  while (i < data.size() && (data[i] == ' ' || data[i] == '\t' || data[i] == '\r' || data[i] == '\n'))
    ++i;
  if (data.size() - i < word.size() || !IEquals(data.substr(i, word.size()), word)) return false;
  i += word.size();
  return i == data.size() || data[i] == ' ' || data[i] == '\t' || data[i] == '\r' ||
         data[i] == '\n';
}

// The format from the content: PLY and OFF by their magic, OBJ by its statements, STL by
// "solid" or by a size that matches its binary header.
MeshFormat Sniff(std::string_view data) {
  if (data.substr(0, 4) == "ply\n" || data.substr(0, 5) == "ply\r\n") return MeshFormat::kPly;
  size_t i = 0;
  while (i < data.size() && (data[i] == ' ' || data[i] == '\n' || data[i] == '\r' || data[i] == '\t')) ++i;
  const std::string_view head = data.substr(i, 8);
  if (head.find("OFF") != std::string_view::npos && head.find("OFF") < 5) return MeshFormat::kOff;
  if (data.size() >= 84 && 84 + 50 * static_cast<uint64_t>(ReadU32(data.data() + 80)) == data.size())
    return MeshFormat::kStl;
  if (StartsWithWord(StripBom(data), "solid")) return MeshFormat::kStl;
  // OBJ: the first statement of a line that is not a comment.
  for (size_t at = 0; at < data.size() && at < 65536;) {
    const size_t nl = data.find('\n', at);
    std::string_view line = data.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
    at = nl == std::string_view::npos ? data.size() : nl + 1;
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    if (line.empty() || line.front() == '#' || line == "\r") continue;
    for (std::string_view kw : {"v ", "vt ", "vn ", "f ", "o ", "g ", "s ", "mtllib ", "usemtl "})
      if (line.substr(0, kw.size()) == kw) return MeshFormat::kObj;
    break;
  }
  return MeshFormat::kAuto;
}

// Largest coordinate magnitude read: beyond it products in the exact predicates would overflow
// and G-code could not print the value (gbuf::kMaxFixedMagnitude).
constexpr double kMaxCoordMm = 1e12;
// Magnitudes below this are read as 0: far below any length a machine knows, and their products
// would underflow in the exact predicates.
constexpr double kFlushMm = 1e-100;

// Checks every vertex: finite, within range; flushes the tiny ones.
Status CheckCoordinates(Mesh& m, const std::string& name) {
  for (size_t k = 0; k < m.vertices.size(); ++k) {
    Eigen::Vector3d& v = m.vertices[k];
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(v[a]) > kMaxCoordMm)
        return Status(ErrorCode::kOutOfRange,
                      "vertex " + std::to_string(k) + " has a coordinate beyond ±1e12 mm (" + std::to_string(v[a]) + ")",
                      {name});
      if (std::fabs(v[a]) < kFlushMm) v[a] = 0;
    }
  }
  return {};
}

// Checks a triangle list and appends the common warnings; `what` names a triangle in messages.
Status Finish(MeshFile& f, const std::string& name) {
  if (f.mesh.triangles.empty())
    return {ErrorCode::kNoTriangles, "the file holds no triangle", SourceLoc{name}};
  int64_t degenerate = 0;
  for (size_t t = 0; t < f.mesh.triangles.size(); ++t)
    if (IsDegenerate(f.mesh, static_cast<int>(t))) ++degenerate;
  if (degenerate > 0)
    f.warnings.push_back(std::to_string(degenerate) +
                         " degenerate (zero-area) triangles; they are kept and cover no area");
  if (f.polygonsSplit > 0)
    f.warnings.push_back(std::to_string(f.polygonsSplit) +
                         " polygons with more than 3 vertices were split into triangle fans");
  return {};
}

// ---------------------------------------------------------------- STL

float ReadF32(const char* p) { return std::bit_cast<float>(ReadU32(p)); }

// Face normals disagreeing with the winding by more than 90° (or not finite) are counted: the
// geometry comes from the vertices, but a CAM engineer should know the exporter was careless.
struct NormalCheck {
  int64_t bad = 0, nonFinite = 0;
  void Add(const Eigen::Vector3d& n, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
           const Eigen::Vector3d& c) {
    if (!n.allFinite()) {
      ++nonFinite;
      return;
    }
    const Eigen::Vector3d w = (b - a).cross(c - a);
    if (n.squaredNorm() == 0 || (w.squaredNorm() > 0 && n.dot(w) <= 0)) ++bad;
  }
  void Report(MeshFile& f) const {
    if (nonFinite > 0)
      f.warnings.push_back(std::to_string(nonFinite) +
                           " facet normals are NaN or infinite; normals are recomputed from the "
                           "vertex order");
    if (bad > 0)
      f.warnings.push_back(std::to_string(bad) +
                           " facet normals are zero or disagree with the vertex order; normals "
                           "are recomputed from the vertex order");
  }
};

Expected<MeshFile> ParseStlBinary(std::string_view data, const std::string& name) {
  MeshFile f;
  f.format = "stl-binary";
  const uint32_t n = ReadU32(data.data() + 80);
  if (n == 0) return Status(ErrorCode::kNoTriangles, "binary STL header says 0 triangles", {name});
  f.mesh.vertices.reserve(static_cast<size_t>(n) * 3);
  f.mesh.triangles.reserve(n);
  NormalCheck normals;
  for (uint32_t t = 0; t < n; ++t) {
    const char* p = data.data() + 84 + static_cast<size_t>(t) * 50;
    Eigen::Vector3d v[3];
    for (int k = 0; k < 3; ++k) {
      v[k] = {ReadF32(p + 12 + 12 * k), ReadF32(p + 16 + 12 * k), ReadF32(p + 20 + 12 * k)};
      if (!v[k].allFinite())
        return Status(ErrorCode::kNonFinite,
                      "triangle " + std::to_string(t) + " (byte " +
                          std::to_string(84 + 50 * static_cast<uint64_t>(t)) + ") vertex " +
                          std::to_string(k + 1) + " has a NaN or infinite coordinate",
                      {name});
    }
    normals.Add(Eigen::Vector3d(ReadF32(p), ReadF32(p + 4), ReadF32(p + 8)), v[0], v[1], v[2]);
    const int32_t base = static_cast<int32_t>(f.mesh.vertices.size());
    for (auto& x : v) f.mesh.vertices.push_back(x);
    f.mesh.triangles.push_back({base, base + 1, base + 2});
  }
  normals.Report(f);
  return f;
}

Status Expect(TextCursor& c, std::string_view word, std::string_view context) {
  const Token t = c.Next();
  if (!IEquals(t.text, word))
    return c.Error(ErrorCode::kSyntax, t,
                   "expected '" + std::string(word) + "'" + std::string(context) + ", found " +
                       Quote(t.text));
  return {};
}

Status ReadNumbers(TextCursor& c, double* out, int n, std::string_view what) {
  for (int k = 0; k < n; ++k) {
    const Token t = c.Next();
    if (!ParseDouble(t.text, out[k]))
      return c.Error(ErrorCode::kSyntax, t,
                     "expected " + std::to_string(n) + " numbers after '" + std::string(what) +
                         "', found " + Quote(t.text));
  }
  return {};
}

Expected<MeshFile> ParseStlAscii(std::string_view data, const std::string& name) {
  MeshFile f;
  f.format = "stl-ascii";
  TextCursor c(data, name);
  GBUF_RETURN_IF_ERROR(Expect(c, "solid", " at the start of an ASCII STL"));
  std::string solidName(c.RestOfLine());
  NormalCheck normals;
  int64_t missingNormals = 0;  // "facet normal" with no numbers: other readers take it, so do we
  int solids = 1;
  for (;;) {
    const Token t = c.Next();
    if (t.text.empty())
      return c.Error(ErrorCode::kSyntax, t,
                     "end of file before 'endsolid' (the file is truncated or was cut short)");
    if (IEquals(t.text, "endsolid")) {
      const std::string endName(c.RestOfLine());
      if (!endName.empty() && endName != solidName)
        f.warnings.push_back("'endsolid " + endName + "' does not match 'solid " + solidName +
                             "'");
      const Token more = c.Next();
      if (more.text.empty()) break;
      if (!IEquals(more.text, "solid"))
        return c.Error(ErrorCode::kSyntax, more,
                       "expected end of file or another 'solid' after 'endsolid', found " +
                           Quote(more.text));
      solidName = std::string(c.RestOfLine());
      ++solids;
      continue;
    }
    if (!IEquals(t.text, "facet"))
      return c.Error(ErrorCode::kSyntax, t, "expected 'facet' or 'endsolid', found " + Quote(t.text));
    const Token facetTok = t;
    GBUF_RETURN_IF_ERROR(Expect(c, "normal", " after 'facet'"));
    double n[3] = {0, 0, 0};
    TextCursor ahead = c;
    const bool noNormal = IEquals(ahead.Next().text, "outer");
    if (noNormal) {
      ++missingNormals;  // the geometry is in the vertices; the normal is recomputed anyway
    } else {
      GBUF_RETURN_IF_ERROR(ReadNumbers(c, n, 3, "facet normal"));
    }
    GBUF_RETURN_IF_ERROR(Expect(c, "outer", " after the facet normal"));
    GBUF_RETURN_IF_ERROR(Expect(c, "loop", " after 'outer'"));
    Eigen::Vector3d v[3];
    int count = 0;
    for (;;) {
      const Token vt = c.Next();
      if (IEquals(vt.text, "endloop")) break;
      if (!IEquals(vt.text, "vertex"))
        return c.Error(ErrorCode::kSyntax, vt, "expected 'vertex' or 'endloop', found " + Quote(vt.text));
      double x[3];
      GBUF_RETURN_IF_ERROR(ReadNumbers(c, x, 3, "vertex"));
      if (count >= 3)
        return c.Error(ErrorCode::kBadFace, vt,
                       "facet has more than 3 vertices; an STL facet is exactly one triangle");
      v[count] = {x[0], x[1], x[2]};
      if (!v[count].allFinite())
        return c.Error(ErrorCode::kNonFinite, vt, "vertex has a NaN or infinite coordinate");
      ++count;
    }
    if (count != 3)
      return c.Error(ErrorCode::kBadFace, facetTok,
                     "facet has " + std::to_string(count) +
                         " vertices; an STL facet is exactly one triangle");
    GBUF_RETURN_IF_ERROR(Expect(c, "endfacet", " after 'endloop'"));
    if (!noNormal) normals.Add(Eigen::Vector3d(n[0], n[1], n[2]), v[0], v[1], v[2]);
    const int32_t base = static_cast<int32_t>(f.mesh.vertices.size());
    for (auto& x : v) f.mesh.vertices.push_back(x);
    f.mesh.triangles.push_back({base, base + 1, base + 2});
  }
  if (solids > 1) f.warnings.push_back(std::to_string(solids) + " solids in one file; all are read");
  if (missingNormals > 0)
    f.warnings.push_back(std::to_string(missingNormals) +
                         " facets have 'facet normal' with no numbers; normals are recomputed from "
                         "the vertex order");
  normals.Report(f);
  return f;
}

bool LooksLikeText(std::string_view data) {
  const size_t n = std::min<size_t>(data.size(), 4096);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char ch = static_cast<unsigned char>(data[i]);
    if (ch == 0 || (ch < 32 && ch != '\n' && ch != '\r' && ch != '\t' && ch != '\f')) return false;
  }
  return true;
}

Expected<MeshFile> ParseStl(std::string_view data, const std::string& name) {
  // "solid" at the very start, whatever follows (wrongHeader.bin.stl has "solid\0\0..."), or
  // after a byte-order mark and blanks (text editors add both).
  const bool solid = (data.size() >= 5 && IEquals(data.substr(0, 5), "solid")) ||
                     StartsWithWord(StripBom(data), "solid");
  const bool sized = data.size() >= 84;
  const uint64_t declared = sized ? ReadU32(data.data() + 80) : 0;
  const uint64_t want = 84 + 50 * declared;
  const bool binaryFits = sized && want == data.size();
  if (binaryFits) {
    auto r = ParseStlBinary(data, name);
    if (r && solid)
      r->warnings.push_back(
          "binary STL whose 80-byte header begins with 'solid' (reserved for ASCII); its size "
          "matches " + std::to_string(declared) + " binary triangles, so it was read as binary");
    return r;
  }
  if (solid) {
    auto r = ParseStlAscii(StripBom(data), name);
    if (r || LooksLikeText(data)) return r;
    return Status(ErrorCode::kAmbiguousHeader,
                  "starts with 'solid' but is not ASCII STL (" + r.status().ToString() +
                      ") and its size, " + std::to_string(data.size()) +
                      " bytes, does not match a binary STL (the header's count " +
                      std::to_string(declared) + " needs " + std::to_string(want) + " bytes)",
                  {name});
  }
  if (!sized)
    return Status(ErrorCode::kTruncated,
                  "binary STL needs at least 84 bytes (header and count), the file has " +
                      std::to_string(data.size()),
                  {name});
  // A common way to break a binary STL: opening it as text and saving it as UTF-8, which turns
  // every byte ≥ 0x80 into the 3-byte replacement character EF BF BD (npm stl-models'
  // misc/multiWordName.bin.stl is such a file).
  const bool mangled = data.find("\xEF\xBF\xBD") != std::string_view::npos;
  return Status(ErrorCode::kTruncated,
                "binary STL header says " + std::to_string(declared) +
                    " triangles, which take 84 + 50·" + std::to_string(declared) + " = " +
                    std::to_string(want) + " bytes, but the file has " +
                    std::to_string(data.size()) + " bytes" +
                    (mangled ? " (it holds UTF-8 replacement characters: it was probably opened "
                               "and saved as text)"
                             : ""),
                {name});
}

// ---------------------------------------------------------------- polygon helpers

// Resolves a 1-based (or negative, relative) OBJ index, or a 0-based OFF/PLY one.
Status AddPolygon(MeshFile& f, const std::vector<int64_t>& idx, TextCursor* c, const Token& t,
                  const std::string& name) {
  if (idx.size() < 3) {
    Status s(ErrorCode::kBadFace,
             "face has " + std::to_string(idx.size()) + " vertices; a face needs at least 3");
    return c ? c->Error(s.code(), t, s.message()) : Status(s.code(), s.message(), {name});
  }
  const int64_t nv = static_cast<int64_t>(f.mesh.vertices.size());
  for (int64_t i : idx) {
    if (i < 0 || i >= nv) {
      std::string msg = "face refers to vertex " + std::to_string(i) + " but only " +
                        std::to_string(nv) + " vertices exist (0-based)";
      return c ? c->Error(ErrorCode::kBadIndex, t, msg)
               : Status(ErrorCode::kBadIndex, msg, {name});
    }
  }
  if (idx.size() > 3) ++f.polygonsSplit;
  for (size_t k = 1; k + 1 < idx.size(); ++k)
    f.mesh.triangles.push_back({static_cast<int32_t>(idx[0]), static_cast<int32_t>(idx[k]),
                                static_cast<int32_t>(idx[k + 1])});
  return {};
}

// ---------------------------------------------------------------- OBJ

Expected<MeshFile> ParseObj(std::string_view data, const std::string& name) {
  MeshFile f;
  f.format = "obj";
  TextCursor c(data, name);
  std::vector<int64_t> idx;
  int64_t ignoredW = 0;
  for (;;) {
    const Token kw = c.Next(true, '#');
    if (kw.text.empty()) break;
    if (kw.text == "v") {
      double x[3];
      for (double& xi : x) {
        const Token t = c.Next(false, '#');
        if (!ParseDouble(t.text, xi))
          return c.Error(ErrorCode::kSyntax, t, "expected 3 numbers after 'v', found " + Quote(t.text));
      }
      // After x y z: one number is a weight w, three or more are vertex colours (MeshLab).
      int extraNumbers = 0;
      double wv = 1;
      for (Token e = c.Next(false, '#'); !e.text.empty(); e = c.Next(false, '#')) {
        double v = 0;
        if (!ParseDouble(e.text, v))
          return c.Error(ErrorCode::kSyntax, e, "unexpected " + Quote(e.text) + " after a vertex");
        if (extraNumbers++ == 0) wv = v;
      }
      if (extraNumbers == 1 && wv != 1) ++ignoredW;
      Eigen::Vector3d p(x[0], x[1], x[2]);
      if (!p.allFinite())
        return c.Error(ErrorCode::kNonFinite, kw, "vertex has a NaN or infinite coordinate");
      f.mesh.vertices.push_back(p);
    } else if (kw.text == "f") {
      idx.clear();
      for (;;) {
        const Token t = c.Next(false, '#');
        if (t.text.empty()) break;
        const std::string_view first = t.text.substr(0, t.text.find('/'));
        int64_t i = 0;
        if (!ParseInt(first, i) || i == 0)
          return c.Error(i == 0 && ParseInt(first, i) ? ErrorCode::kBadIndex : ErrorCode::kSyntax, t,
                         "expected a vertex index (1-based, or negative from the end), found " +
                             Quote(t.text));
        const int64_t nv = static_cast<int64_t>(f.mesh.vertices.size());
        const int64_t resolved = i > 0 ? i - 1 : nv + i;
        if (resolved < 0 || resolved >= nv)
          return c.Error(ErrorCode::kBadIndex, t,
                         "face refers to vertex " + std::string(first) + " but only " +
                             std::to_string(nv) + " vertices are defined before this line");
        idx.push_back(resolved);
      }
      GBUF_RETURN_IF_ERROR(AddPolygon(f, idx, &c, kw, name));
    } else {
      c.SkipLine();  // vt, vn, g, o, s, usemtl, mtllib, l, p...: no geometry we mill
      continue;
    }
    // Anything left on the line after v/f is an error, not silently ignored.
    const Token extra = c.Next(false, '#');
    if (!extra.text.empty())
      return c.Error(ErrorCode::kSyntax, extra, "unexpected " + Quote(extra.text) + " at end of line");
  }
  if (ignoredW > 0)
    f.warnings.push_back(std::to_string(ignoredW) + " vertices have a weight w != 1; it is ignored");
  return f;
}

// ---------------------------------------------------------------- OFF

Expected<MeshFile> ParseOff(std::string_view data, const std::string& name) {
  MeshFile f;
  f.format = "off";
  TextCursor c(data, name);
  const Token head = c.Next(true, '#');
  const std::string_view h = head.text;
  if (h.size() < 3 || h.substr(h.size() - 3) != "OFF")
    return c.Error(ErrorCode::kSyntax, head, "expected an 'OFF' header, found " + Quote(h));
  if (h.find('4') != std::string_view::npos || h.find('n') != std::string_view::npos)
    return c.Error(ErrorCode::kUnsupported, head, "4-D and n-D OFF files are not supported");
  {
    // "OFF BINARY" is a different encoding.
    TextCursor peek = c;
    const Token b = peek.Next(false, '#');
    if (b.text == "BINARY")
      return c.Error(ErrorCode::kUnsupported, b, "binary OFF is not supported; write ASCII OFF");
  }
  int64_t counts[3];
  for (int64_t& n : counts) {
    const Token t = c.Next(true, '#');
    if (!ParseInt(t.text, n) || n < 0)
      return c.Error(ErrorCode::kSyntax, t,
                     "expected the counts 'vertices faces edges' after the header, found " +
                         Quote(t.text));
  }
  const int64_t limit = static_cast<int64_t>(data.size());  // a count can't exceed the bytes
  if (counts[0] > limit || counts[1] > limit)
    return Status(ErrorCode::kTruncated,
                  "header declares " + std::to_string(counts[0]) + " vertices and " +
                      std::to_string(counts[1]) + " faces, more than the file can hold",
                  {name, head.line});
  // Never reserve more than the file could hold (at least 6 bytes a vertex: "0 0 0\n").
  f.mesh.vertices.reserve(static_cast<size_t>(std::min<int64_t>(counts[0], limit / 6)));
  c.SkipLine();
  for (int64_t v = 0; v < counts[0]; ++v) {
    // One vertex a line: its first three numbers (colours, normals may follow).
    const Token first = c.Next(true, '#');
    if (first.text.empty())
      return c.Error(ErrorCode::kTruncated, first,
                     "file ends after " + std::to_string(v) + " of " + std::to_string(counts[0]) + " vertices");
    double x[3];
    Token t = first;
    for (int k = 0; k < 3; ++k) {
      if (k > 0) t = c.Next(false, '#');
      if (t.text.empty())
        return c.Error(ErrorCode::kSyntax, t, "vertex line has fewer than 3 coordinates");
      if (!ParseDouble(t.text, x[k]))
        return c.Error(ErrorCode::kSyntax, t, "expected a vertex coordinate, found " + Quote(t.text));
    }
    Eigen::Vector3d p(x[0], x[1], x[2]);
    if (!p.allFinite()) return c.Error(ErrorCode::kNonFinite, first, "vertex has a NaN or infinite coordinate");
    f.mesh.vertices.push_back(p);
    c.SkipLine();  // colours, normals, texture coordinates
  }
  std::vector<int64_t> idx;
  for (int64_t k = 0; k < counts[1]; ++k) {
    const Token nt = c.Next(true, '#');
    if (nt.text.empty())
      return c.Error(ErrorCode::kTruncated, nt,
                     "file ends after " + std::to_string(k) + " of " + std::to_string(counts[1]) +
                         " faces");
    int64_t n = 0;
    if (!ParseInt(nt.text, n) || n < 0 || n > limit)
      return c.Error(ErrorCode::kSyntax, nt, "expected a face's vertex count, found " + Quote(nt.text));
    idx.clear();
    for (int64_t i = 0; i < n; ++i) {
      const Token t = c.Next(false, '#');
      int64_t vi = 0;
      if (!ParseInt(t.text, vi))
        return c.Error(ErrorCode::kSyntax, t,
                       "face declares " + std::to_string(n) + " vertices; expected an index, found " +
                           Quote(t.text));
      idx.push_back(vi);
    }
    GBUF_RETURN_IF_ERROR(AddPolygon(f, idx, &c, nt, name));
    c.SkipLine();  // face colour
  }
  return f;
}

// ---------------------------------------------------------------- PLY

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64, kBad };

PlyType PlyTypeOf(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::kI8;
  if (s == "uchar" || s == "uint8") return PlyType::kU8;
  if (s == "short" || s == "int16") return PlyType::kI16;
  if (s == "ushort" || s == "uint16") return PlyType::kU16;
  if (s == "int" || s == "int32") return PlyType::kI32;
  if (s == "uint" || s == "uint32") return PlyType::kU32;
  if (s == "float" || s == "float32") return PlyType::kF32;
  if (s == "double" || s == "float64") return PlyType::kF64;
  return PlyType::kBad;
}

int PlySize(PlyType t) {
  switch (t) {
    case PlyType::kI8:
    case PlyType::kU8:
      return 1;
    case PlyType::kI16:
    case PlyType::kU16:
      return 2;
    case PlyType::kI32:
    case PlyType::kU32:
    case PlyType::kF32:
      return 4;
    case PlyType::kF64:
      return 8;
    case PlyType::kBad:
      break;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kBad;
  bool list = false;
  PlyType countType = PlyType::kBad;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> props;
  int line = 0;
};

// Reads PLY values in one encoding: ASCII tokens or binary of either byte order.
class PlyReader {
 public:
  PlyReader(std::string_view data, size_t pos, int encoding, TextCursor* text)
      : data_(data), pos_(pos), enc_(encoding), text_(text) {}

  // Returns false at end of data or on a malformed ASCII number.
  bool Read(PlyType t, double& v) {
    if (enc_ == 0) {
      const Token tok = text_->Next();
      last_ = tok;
      if (tok.text.empty() || !ParseDouble(tok.text, v)) return false;
      if (t != PlyType::kF32 && t != PlyType::kF64 && v != std::floor(v)) return false;
      return true;
    }
    const int n = PlySize(t);
    if (pos_ + static_cast<size_t>(n) > data_.size()) return false;
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    const bool swap = (enc_ == 2) != (std::endian::native == std::endian::big);
    if (swap) std::reverse(b, b + n);
    switch (t) {
      case PlyType::kI8: v = static_cast<int8_t>(b[0]); break;
      case PlyType::kU8: v = b[0]; break;
      case PlyType::kI16: { int16_t x; std::memcpy(&x, b, 2); v = x; break; }
      case PlyType::kU16: { uint16_t x; std::memcpy(&x, b, 2); v = x; break; }
      case PlyType::kI32: { int32_t x; std::memcpy(&x, b, 4); v = x; break; }
      case PlyType::kU32: { uint32_t x; std::memcpy(&x, b, 4); v = x; break; }
      case PlyType::kF32: { float x; std::memcpy(&x, b, 4); v = x; break; }
      case PlyType::kF64: { std::memcpy(&v, b, 8); break; }
      case PlyType::kBad: return false;
    }
    return true;
  }

  // ASCII: the token's line:column; binary: the file (messages name the element index).
  SourceLoc Loc(const std::string& name) const {
    return enc_ == 0 ? text_->Loc(last_) : SourceLoc{name};
  }

 private:
  std::string_view data_;
  size_t pos_;
  int enc_;  // 0 ascii, 1 little endian, 2 big endian
  TextCursor* text_;
  Token last_;
};

Expected<MeshFile> ParsePly(std::string_view data, const std::string& name) {
  MeshFile f;
  TextCursor c(data, name);
  GBUF_RETURN_IF_ERROR(Expect(c, "ply", " as the first line of a PLY file"));
  int encoding = -1;
  std::vector<PlyElement> elements;
  for (;;) {
    const Token kw = c.Next();
    if (kw.text.empty())
      return c.Error(ErrorCode::kSyntax, kw, "end of file inside the PLY header (no 'end_header')");
    if (kw.text == "end_header") {
      c.NextLine();  // binary data starts right after this newline
      break;
    }
    if (kw.text == "comment" || kw.text == "obj_info") {
      c.SkipLine();
    } else if (kw.text == "format") {
      const Token e = c.Next(false);
      if (e.text == "ascii") encoding = 0;
      else if (e.text == "binary_little_endian") encoding = 1;
      else if (e.text == "binary_big_endian") encoding = 2;
      else return c.Error(ErrorCode::kSyntax, e, "unknown PLY format " + Quote(e.text));
      c.SkipLine();
    } else if (kw.text == "element") {
      PlyElement el;
      el.line = kw.line;
      const Token n = c.Next(false), cnt = c.Next(false);
      el.name = std::string(n.text);
      if (el.name.empty() || !ParseInt(cnt.text, el.count) || el.count < 0 ||
          el.count > static_cast<int64_t>(data.size()))
        return c.Error(ErrorCode::kSyntax, cnt,
                       "expected 'element NAME COUNT' with a count the file can hold, found " +
                           Quote(cnt.text));
      elements.push_back(std::move(el));
    } else if (kw.text == "property") {
      if (elements.empty())
        return c.Error(ErrorCode::kSyntax, kw, "'property' before any 'element'");
      PlyProperty p;
      Token t = c.Next(false);
      if (t.text == "list") {
        p.list = true;
        const Token ct = c.Next(false);
        p.countType = PlyTypeOf(ct.text);
        if (p.countType == PlyType::kBad || p.countType == PlyType::kF32 ||
            p.countType == PlyType::kF64)
          return c.Error(ErrorCode::kSyntax, ct, "bad list count type " + Quote(ct.text));
        t = c.Next(false);
      }
      p.type = PlyTypeOf(t.text);
      if (p.type == PlyType::kBad)
        return c.Error(ErrorCode::kSyntax, t, "unknown property type " + Quote(t.text));
      p.name = std::string(c.Next(false).text);
      elements.back().props.push_back(std::move(p));
    } else {
      return c.Error(ErrorCode::kSyntax, kw, "unknown PLY header line " + Quote(kw.text));
    }
  }
  if (encoding < 0) return Status(ErrorCode::kSyntax, "PLY header has no 'format' line", {name});
  f.format = encoding == 0 ? "ply-ascii" : encoding == 1 ? "ply-binary-le" : "ply-binary-be";

  PlyReader rd(data, c.pos(), encoding, &c);
  std::vector<int64_t> idx;
  bool sawVertex = false;
  for (const PlyElement& el : elements) {
    const bool isVertex = el.name == "vertex";
    const bool isFace = el.name == "face";
    int px = -1, py = -1, pz = -1, pf = -1;
    for (size_t k = 0; k < el.props.size(); ++k) {
      const PlyProperty& p = el.props[k];
      if (isVertex && !p.list) {
        if (p.name == "x") px = static_cast<int>(k);
        if (p.name == "y") py = static_cast<int>(k);
        if (p.name == "z") pz = static_cast<int>(k);
      }
      if (isFace && p.list && (p.name == "vertex_indices" || p.name == "vertex_index"))
        pf = static_cast<int>(k);
    }
    if (isVertex && (px < 0 || py < 0 || pz < 0))
      return Status(ErrorCode::kSyntax, "element 'vertex' lacks an x, y or z property",
                    {name, el.line});
    if (isFace && pf < 0)
      return Status(ErrorCode::kSyntax, "element 'face' lacks a 'vertex_indices' list",
                    {name, el.line});
    if (isFace && !sawVertex)
      return Status(ErrorCode::kSyntax, "element 'face' comes before element 'vertex'",
                    {name, el.line});
    sawVertex = sawVertex || isVertex;
    for (int64_t e = 0; e < el.count; ++e) {
      double xyz[3] = {0, 0, 0};
      idx.clear();
      for (size_t k = 0; k < el.props.size(); ++k) {
        const PlyProperty& p = el.props[k];
        auto fail = [&](const char* what) {
          return Status(encoding == 0 ? ErrorCode::kSyntax : ErrorCode::kTruncated,
                        std::string(what) + " in " + el.name + " " + std::to_string(e) +
                            ", property '" + p.name + "'",
                        rd.Loc(name));
        };
        if (p.list) {
          double n = 0;
          if (!rd.Read(p.countType, n) || n < 0 || n != std::floor(n)) return fail("bad or missing list count");
          if (n > static_cast<double>(data.size())) return fail("list count larger than the file");
          for (int64_t i = 0; i < static_cast<int64_t>(n); ++i) {
            double v = 0;
            if (!rd.Read(p.type, v)) return fail("bad or missing list value");
            if (static_cast<int>(k) == pf) {
              // Indices stored as floats must still be whole numbers in range.
              if (!(v >= 0 && v < 2147483647.0) || v != std::floor(v)) return fail("vertex index that is not a whole number >= 0");
              idx.push_back(static_cast<int64_t>(v));
            }
          }
        } else {
          double v = 0;
          if (!rd.Read(p.type, v)) return fail("bad or missing value");
          if (static_cast<int>(k) == px) xyz[0] = v;
          if (static_cast<int>(k) == py) xyz[1] = v;
          if (static_cast<int>(k) == pz) xyz[2] = v;
        }
      }
      if (isVertex) {
        Eigen::Vector3d p(xyz[0], xyz[1], xyz[2]);
        if (!p.allFinite())
          return Status(ErrorCode::kNonFinite,
                        "vertex " + std::to_string(e) + " has a NaN or infinite coordinate",
                        rd.Loc(name));
        f.mesh.vertices.push_back(p);
      } else if (isFace) {
        const SourceLoc loc = rd.Loc(name);
        Status s = AddPolygon(f, idx, nullptr, Token{}, name);
        if (!s.ok())
          return Status(s.code(), "face " + std::to_string(e) + ": " + s.message(), loc);
      }
    }
  }
  return f;
}

}  // namespace

Expected<MeshFile> ParseMesh(std::string_view data, const std::string& name, MeshFormat format) {
  if (data.empty()) return Status(ErrorCode::kEmptyFile, "the file is empty (0 bytes)", {name});
  if (format == MeshFormat::kAuto) format = Sniff(data);
  Expected<MeshFile> r = Status(ErrorCode::kUnknownFormat,
                                "not a mesh format gbcam reads (STL, OBJ, OFF, PLY)", {name});
  switch (format) {
    case MeshFormat::kStl: r = ParseStl(data, name); break;
    case MeshFormat::kObj: r = ParseObj(data, name); break;
    case MeshFormat::kOff: r = ParseOff(data, name); break;
    case MeshFormat::kPly: r = ParsePly(data, name); break;
    case MeshFormat::kAuto: break;
  }
  if (!r) return r;
  MeshFile f = std::move(r).value();
  GBUF_RETURN_IF_ERROR(CheckCoordinates(f.mesh, name));
  if (f.format.rfind("stl", 0) == 0) f.mesh = WeldExact(f.mesh);
  GBUF_RETURN_IF_ERROR(Finish(f, name));
  return f;
}

Expected<MeshFile> ReadMesh(const std::string& path, MeshFormat format) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return bytes.status();
  if (format == MeshFormat::kAuto) format = FormatFromExtension(path);
  return ParseMesh(*bytes, path, format);
}

Status WriteStlBinary(const Mesh& mesh, const std::string& path) {
  std::string out(84, '\0');
  const char header[] = "gbcam binary STL (mm)";
  std::memcpy(out.data(), header, sizeof(header) - 1);
  const uint32_t n = static_cast<uint32_t>(mesh.triangles.size());
  std::memcpy(out.data() + 80, &n, 4);
  out.reserve(84 + 50 * static_cast<size_t>(n));
  auto put = [&out](float v) {
    char b[4];
    std::memcpy(b, &v, 4);
    out.append(b, 4);
  };
  for (uint32_t t = 0; t < n; ++t) {
    const Eigen::Vector3d &a = mesh.v(static_cast<int>(t), 0), &b = mesh.v(static_cast<int>(t), 1),
                          &c = mesh.v(static_cast<int>(t), 2);
    Eigen::Vector3d nn = (b - a).cross(c - a);
    if (nn.norm() > 0) nn.normalize();
    for (int k = 0; k < 3; ++k) put(static_cast<float>(nn[k]));
    for (const auto* p : {&a, &b, &c})
      for (int k = 0; k < 3; ++k) put(static_cast<float>((*p)[k]));
    out.append(2, '\0');
  }
  return WriteFileAtomic(path, out);
}

}  // namespace gbuf
