// CSG readers: OpenSCAD's flattened .csg export (a tokenizer and a recursive-descent parser into a
// small syntax tree, then a builder into CsgNode/Shape2) and the TOML form (toml++). See csg_io.h.
#include "gbuf/csg_io.h"

#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <utility>

#include "gbuf/file_io.h"
#include "gbuf/mesh_io.h"

namespace gbuf {
namespace {

// Nesting limit for blocks, vectors and TOML tables: the parsers and builders recurse, and a
// fuzzed or generated file must give an error rather than overflow the stack. OpenSCAD's own
// exports of real parts nest a few dozen levels at most.
constexpr int kMaxDepth = 400;

Status TooDeep(SourceLoc loc) {
  return Status(ErrorCode::kTooLarge, "nesting deeper than " + std::to_string(kMaxDepth) + " levels",
                std::move(loc));
}

// The shortest text that reads back as `v` ("30", "0.1"), for messages; locale-independent.
std::string Shortest(double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

// The folder that relative mesh paths (import(), `mesh = ...`) are resolved against.
std::string Resolve(const std::string& sourceName, const std::string& file) {
  const std::filesystem::path p(file);
  if (p.is_absolute()) return file;
  return (std::filesystem::path(sourceName).parent_path() / p).lexically_normal().string();
}

// Reads a mesh leaf; errors keep the mesh reader's code and location and say where it was named.
Status ReadMeshLeaf(const std::string& path, const SourceLoc& where, Mesh& out) {
  auto mf = ReadMesh(path);
  if (!mf) {
    const Status& s = mf.status();
    return Status(s.code(), s.message() + " (mesh named at " + where.ToString() + ")",
                  s.loc().empty() ? where : s.loc());
  }
  out = std::move(mf->mesh);
  return {};
}

// ---- Shared tree simplification: empty results are unions without children. ----------------

bool IsEmpty(const CsgNode& n) { return n.kind == CsgNode::Kind::kUnion && n.children.empty(); }
bool IsEmpty(const Shape2& s) { return s.kind == Shape2::Kind::kUnion && s.children.empty(); }

// Places `child` under frame T: T ∘ child.
void Compose(const Affine3& T, CsgNode& child) { child.transform = T * child.transform; }
void Compose(const Eigen::Matrix2d& A, const Eigen::Vector2d& b, Shape2& child) {
  child.b = A * child.b + b;
  child.A = A * child.A;
}

// The union of `kids` in frame T. Empty kids are dropped and nested unions spliced (their frames
// composed into their children); one remaining kid becomes the result with T ∘ its transform.
CsgNode Union3(std::vector<CsgNode> kids, const Affine3& T, const SourceLoc& loc) {
  CsgNode u;
  u.kind = CsgNode::Kind::kUnion;
  u.loc = loc;
  for (CsgNode& k : kids) {
    if (IsEmpty(k)) continue;
    if (k.kind == CsgNode::Kind::kUnion) {
      for (CsgNode& g : k.children) {
        Compose(k.transform, g);
        u.children.push_back(std::move(g));
      }
    } else {
      u.children.push_back(std::move(k));
    }
  }
  if (u.children.size() == 1) {
    CsgNode c = std::move(u.children.front());
    Compose(T, c);
    return c;
  }
  if (!u.children.empty()) u.transform = T;
  return u;
}

// children[0] minus the rest: empty when the first operand is; empty subtrahends are dropped.
CsgNode Difference3(std::vector<CsgNode> kids, const SourceLoc& loc) {
  CsgNode d;
  d.loc = loc;
  if (kids.empty() || IsEmpty(kids.front())) return d;
  d.kind = CsgNode::Kind::kDifference;
  for (CsgNode& k : kids)
    if (!IsEmpty(k)) d.children.push_back(std::move(k));
  if (d.children.size() == 1) return std::move(d.children.front());
  return d;
}

// Empty when any operand is (or when there is none).
CsgNode Intersection3(std::vector<CsgNode> kids, const SourceLoc& loc) {
  CsgNode r;
  r.loc = loc;
  if (kids.empty()) return r;
  for (const CsgNode& k : kids)
    if (IsEmpty(k)) return r;
  if (kids.size() == 1) return std::move(kids.front());
  r.kind = CsgNode::Kind::kIntersection;
  r.children = std::move(kids);
  return r;
}

Shape2 Union2(std::vector<Shape2> kids, const Eigen::Matrix2d& A, const Eigen::Vector2d& b) {
  Shape2 u;
  u.kind = Shape2::Kind::kUnion;
  for (Shape2& k : kids) {
    if (IsEmpty(k)) continue;
    if (k.kind == Shape2::Kind::kUnion) {
      for (Shape2& g : k.children) {
        Compose(k.A, k.b, g);
        u.children.push_back(std::move(g));
      }
    } else {
      u.children.push_back(std::move(k));
    }
  }
  if (u.children.size() == 1) {
    Shape2 c = std::move(u.children.front());
    Compose(A, b, c);
    return c;
  }
  if (!u.children.empty()) {
    u.A = A;
    u.b = b;
  }
  return u;
}

Shape2 Difference2(std::vector<Shape2> kids) {
  Shape2 d;
  d.kind = Shape2::Kind::kUnion;
  if (kids.empty() || IsEmpty(kids.front())) return d;
  d.kind = Shape2::Kind::kDifference;
  for (Shape2& k : kids)
    if (!IsEmpty(k)) d.children.push_back(std::move(k));
  if (d.children.size() == 1) return std::move(d.children.front());
  return d;
}

Shape2 Intersection2(std::vector<Shape2> kids) {
  Shape2 r;
  r.kind = Shape2::Kind::kUnion;
  if (kids.empty()) return r;
  for (const Shape2& k : kids)
    if (IsEmpty(k)) return r;
  if (kids.size() == 1) return std::move(kids.front());
  r.kind = Shape2::Kind::kIntersection;
  r.children = std::move(kids);
  return r;
}

// Triangulates one polygonal face whose indices `f` are counter-clockwise seen from outside.
// Convex faces (the usual case) become a fan from f[0]; non-convex ones are ear-clipped in the
// plane of the face's dominant axis, so no triangle covers a notch.
void TriangulateFace(const std::vector<Eigen::Vector3d>& pts, const std::vector<int32_t>& f,
                     std::vector<std::array<int32_t, 3>>& out) {
  const size_t n = f.size();
  auto fan = [&](const std::vector<size_t>& idx) {
    for (size_t i = 1; i + 1 < idx.size(); ++i) out.push_back({f[idx[0]], f[idx[i]], f[idx[i + 1]]});
  };
  std::vector<size_t> idx(n);
  for (size_t i = 0; i < n; ++i) idx[i] = i;
  if (n == 3) {
    fan(idx);
    return;
  }
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // Newell's normal
  for (size_t i = 0; i < n; ++i) normal += pts[f[i]].cross(pts[f[(i + 1) % n]]);
  int ax = 0;
  normal.cwiseAbs().maxCoeff(&ax);
  if (normal[ax] == 0) {
    fan(idx);
    return;
  }
  // (u, v) = the two other axes in cyclic order, so the projected winding has the sign of
  // normal[ax]; flipping v for a negative one makes every face counter-clockwise in 2-D.
  const int u = (ax + 1) % 3, v = (ax + 2) % 3;
  const double flip = normal[ax] > 0 ? 1.0 : -1.0;
  std::vector<Eigen::Vector2d> p(n);
  for (size_t i = 0; i < n; ++i) p[i] = {pts[f[i]][u], flip * pts[f[i]][v]};
  auto cross = [&](size_t a, size_t b, size_t c) {
    return (p[b] - p[a]).x() * (p[c] - p[a]).y() - (p[b] - p[a]).y() * (p[c] - p[a]).x();
  };
  bool convex = true;
  for (size_t i = 0; i < n && convex; ++i) convex = cross(i, (i + 1) % n, (i + 2) % n) >= 0;
  if (convex) {
    fan(idx);
    return;
  }
  while (idx.size() > 3) {
    const size_t m = idx.size();
    bool clipped = false;
    for (size_t i = 0; i < m && !clipped; ++i) {
      const size_t a = idx[(i + m - 1) % m], b = idx[i], c = idx[(i + 1) % m];
      if (cross(a, b, c) <= 0) continue;
      bool empty = true;
      for (size_t j = 0; j < m && empty; ++j) {
        const size_t q = idx[j];
        if (q == a || q == b || q == c || p[q] == p[a] || p[q] == p[b] || p[q] == p[c]) continue;
        empty = !(cross(a, b, q) >= 0 && cross(b, c, q) >= 0 && cross(c, a, q) >= 0);
      }
      if (!empty) continue;
      out.push_back({f[a], f[b], f[c]});
      idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(i));
      clipped = true;
    }
    if (!clipped) break;  // self-intersecting face: fan what is left
  }
  fan(idx);
}

// =============================================================================================
// OpenSCAD .csg
// =============================================================================================

struct Value {
  enum class Type { kUndef, kBool, kNumber, kString, kVector };
  Type type = Type::kUndef;
  double num = 0;
  bool b = false;
  std::string str;
  std::vector<Value> items;
  int line = 0, col = 0;
};

struct Arg {
  std::string key;  // empty: positional
  Value value;
};

struct ScadNode {
  std::string name;
  std::vector<Arg> args;
  std::vector<ScadNode> children;
  int line = 0, col = 0;
};

enum class Tok { kEnd, kIdent, kNumber, kString, kPunct };

struct Token {
  Tok type = Tok::kEnd;
  std::string text;  // identifier, punctuation, string contents (unescaped), number as written
  double num = 0;
  int line = 1, col = 1;
};

bool IdentStart(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == '$'; }
bool IdentChar(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '$'; }
bool Digit(char c) { return c >= '0' && c <= '9'; }

// Decimal exponent of the first significant digit of a number literal whose double conversion
// overflowed or underflowed: < 0 means underflow (the value is ±0), otherwise overflow.
int64_t DecimalMagnitude(std::string_view s) {
  if (!s.empty() && (s[0] == '-' || s[0] == '+')) s.remove_prefix(1);
  const size_t e = s.find_first_of("eE");
  int64_t exp = 0;
  if (e != std::string_view::npos) {
    std::string_view es = s.substr(e + 1);
    if (!es.empty() && es[0] == '+') es.remove_prefix(1);
    // An exponent beyond int64 saturates; its sign still tells overflow from underflow.
    if (std::from_chars(es.data(), es.data() + es.size(), exp).ec != std::errc())
      exp = (!es.empty() && es[0] == '-') ? -(int64_t{1} << 40) : (int64_t{1} << 40);
    s = s.substr(0, e);
  }
  const size_t dot = s.find('.');
  const std::string_view ip = s.substr(0, dot);
  const std::string_view fp = dot == std::string_view::npos ? std::string_view() : s.substr(dot + 1);
  const size_t nz = ip.find_first_not_of('0');
  if (nz != std::string_view::npos) return static_cast<int64_t>(ip.size() - nz) - 1 + exp;
  const size_t fz = fp.find_first_not_of('0');
  if (fz == std::string_view::npos) return -1;  // all zeros
  return -static_cast<int64_t>(fz) - 1 + exp;
}

class Lexer {
 public:
  Lexer(std::string_view s, const std::string& file) : s_(s), file_(file) {
    if (s_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = lineStart_ = 3;  // a UTF-8 byte order mark
  }

  Status Next(Token& t) {
    GBUF_RETURN_IF_ERROR(SkipSpace());
    t = Token{};
    t.line = line_;
    t.col = Col();
    if (pos_ >= s_.size()) return {};
    const char c = s_[pos_];
    const char c1 = pos_ + 1 < s_.size() ? s_[pos_ + 1] : '\0';
    const char c2 = pos_ + 2 < s_.size() ? s_[pos_ + 2] : '\0';
    if (IdentStart(c) || ((c == '-' || c == '+') && std::isalpha(static_cast<unsigned char>(c1)))) {
      // A sign before letters only occurs in OpenSCAD's "-inf" and "-nan"; the parser rejects
      // any other word after a sign.
      const size_t start = pos_++;
      while (pos_ < s_.size() && IdentChar(s_[pos_])) ++pos_;
      t.type = Tok::kIdent;
      t.text = std::string(s_.substr(start, pos_ - start));
      return {};
    }
    if (Digit(c) || (c == '.' && Digit(c1)) ||
        ((c == '-' || c == '+') && (Digit(c1) || (c1 == '.' && Digit(c2)))))
      return Number(t);
    if (c == '"') return String(t);
    if (std::string_view("(){}[]=,;#%!*").find(c) != std::string_view::npos) {
      ++pos_;
      t.type = Tok::kPunct;
      t.text = std::string(1, c);
      return {};
    }
    const bool printable = c >= 0x21 && c < 0x7f;
    return Status(ErrorCode::kSyntax,
                  printable ? std::string("unexpected character '") + c + "'"
                            : "unexpected byte " + std::to_string(static_cast<unsigned char>(c)),
                  SourceLoc{file_, t.line, t.col});
  }

 private:
  int Col() const { return static_cast<int>(pos_ - lineStart_) + 1; }
  void NewLine() {
    ++line_;
    lineStart_ = pos_;
  }

  Status SkipSpace() {
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '\n') {
        ++pos_;
        NewLine();
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos_;
      } else if (c == '/' && pos_ + 1 < s_.size() && s_[pos_ + 1] == '/') {
        while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
      } else if (c == '/' && pos_ + 1 < s_.size() && s_[pos_ + 1] == '*') {
        const SourceLoc open{file_, line_, Col()};
        pos_ += 2;
        for (;;) {
          if (pos_ >= s_.size()) return Status(ErrorCode::kSyntax, "unterminated /* comment", open);
          if (s_[pos_] == '*' && pos_ + 1 < s_.size() && s_[pos_ + 1] == '/') {
            pos_ += 2;
            break;
          }
          if (s_[pos_++] == '\n') NewLine();
        }
      } else {
        break;
      }
    }
    return {};
  }

  Status Number(Token& t) {
    const size_t start = pos_;
    if (s_[pos_] == '-' || s_[pos_] == '+') ++pos_;
    while (pos_ < s_.size() && Digit(s_[pos_])) ++pos_;
    if (pos_ < s_.size() && s_[pos_] == '.') {
      ++pos_;
      while (pos_ < s_.size() && Digit(s_[pos_])) ++pos_;
    }
    if (pos_ < s_.size() && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      size_t q = pos_ + 1;
      if (q < s_.size() && (s_[q] == '-' || s_[q] == '+')) ++q;
      if (q < s_.size() && Digit(s_[q])) {
        pos_ = q;
        while (pos_ < s_.size() && Digit(s_[pos_])) ++pos_;
      }
    }
    const SourceLoc loc{file_, t.line, t.col};
    if (pos_ < s_.size() && (IdentChar(s_[pos_]) || s_[pos_] == '.')) {
      while (pos_ < s_.size() && (IdentChar(s_[pos_]) || s_[pos_] == '.')) ++pos_;
      return Status(ErrorCode::kSyntax,
                    "malformed number '" + std::string(s_.substr(start, pos_ - start)) + "'", loc);
    }
    t.type = Tok::kNumber;
    t.text = std::string(s_.substr(start, pos_ - start));
    std::string_view digits = t.text;
    if (digits[0] == '+') digits.remove_prefix(1);
    const auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), t.num);
    if (ec == std::errc::result_out_of_range) {
      if (DecimalMagnitude(digits) >= 0)
        return Status(ErrorCode::kNonFinite, "number '" + t.text + "' overflows a double", loc);
      t.num = digits[0] == '-' ? -0.0 : 0.0;
    } else if (ec != std::errc() || p != digits.data() + digits.size()) {
      return Status(ErrorCode::kSyntax, "malformed number '" + t.text + "'", loc);
    }
    return {};
  }

  Status String(Token& t) {
    const SourceLoc open{file_, t.line, t.col};
    ++pos_;
    t.type = Tok::kString;
    for (;;) {
      if (pos_ >= s_.size()) return Status(ErrorCode::kSyntax, "unterminated string", open);
      const char c = s_[pos_++];
      if (c == '"') return {};
      if (c == '\n') NewLine();
      if (c != '\\') {
        t.text += c;
        continue;
      }
      if (pos_ >= s_.size()) return Status(ErrorCode::kSyntax, "unterminated string", open);
      const char e = s_[pos_++];
      switch (e) {
        case 'n':
          t.text += '\n';
          break;
        case 't':
          t.text += '\t';
          break;
        case 'r':
          t.text += '\r';
          break;
        case '"':
          t.text += '"';
          break;
        case '\\':
          t.text += '\\';
          break;
        default:  // \x41, \u20AC...: kept as written (only file names and colours are strings)
          t.text += '\\';
          t.text += e;
          if (e == '\n') NewLine();
      }
    }
  }

  std::string_view s_;
  const std::string& file_;
  size_t pos_ = 0;
  int line_ = 1;
  size_t lineStart_ = 0;
};

// The nodes this reader builds, and those OpenSCAD can export that it does not.
bool Supported(std::string_view n) {
  static constexpr std::string_view kNames[] = {
      "multmatrix",     "cube",    "sphere", "cylinder", "polyhedron", "linear_extrude",
      "rotate_extrude", "polygon", "circle", "square",   "union",      "difference",
      "intersection",   "group",   "render", "color",    "colour",     "import"};
  return std::find(std::begin(kNames), std::end(kNames), n) != std::end(kNames);
}

bool KnownUnsupported(std::string_view n) {
  static constexpr std::string_view kNames[] = {"hull",    "minkowski", "offset", "projection",
                                                "surface", "text",      "resize", "fill",
                                                "roof",    "glide",     "subdiv"};
  return std::find(std::begin(kNames), std::end(kNames), n) != std::end(kNames);
}

class ScadParser {
 public:
  ScadParser(std::string_view text, const std::string& file) : lex_(text, file), file_(file) {}

  Status Parse(std::vector<ScadNode>& out) {
    GBUF_RETURN_IF_ERROR(Advance());
    return Statements(out, nullptr, false, 0);
  }

 private:
  Status Advance() { return lex_.Next(cur_); }
  SourceLoc Loc(const Token& t) const { return SourceLoc{file_, t.line, t.col}; }
  bool IsPunct(char c) const { return cur_.type == Tok::kPunct && cur_.text[0] == c; }

  std::string Describe(const Token& t) const {
    switch (t.type) {
      case Tok::kEnd:
        return "end of file";
      case Tok::kString:
        return "a string";
      default:
        return "'" + t.text + "'";
    }
  }
  Status Unexpected(const std::string& wanted) const {
    return Status(ErrorCode::kSyntax, "expected " + wanted + ", found " + Describe(cur_), Loc(cur_));
  }
  Status Expect(char c, const std::string& wanted) {
    if (!IsPunct(c)) return Unexpected(wanted);
    return Advance();
  }

  // Statements up to the end of input (top level) or the '}' closing `open`. Nodes under a
  // background (%) or disabled (*) modifier are parsed but dropped: OpenSCAD does not render them.
  Status Statements(std::vector<ScadNode>& out, const Token* open, bool dropped, int depth) {
    for (;;) {
      if (cur_.type == Tok::kEnd) {
        if (!open) return {};
        return Status(ErrorCode::kSyntax, "missing '}' for the '{' at line " + std::to_string(open->line),
                      Loc(cur_));
      }
      if (IsPunct('}')) {
        if (open) return {};
        return Status(ErrorCode::kSyntax, "unexpected '}' (no block is open)", Loc(cur_));
      }
      if (IsPunct(';')) {
        GBUF_RETURN_IF_ERROR(Advance());
        continue;
      }
      ScadNode n;
      bool drop = dropped;
      GBUF_RETURN_IF_ERROR(Statement(n, drop, depth));
      if (!drop) out.push_back(std::move(n));
    }
  }

  Status Statement(ScadNode& n, bool& drop, int depth) {
    if (depth > kMaxDepth) return TooDeep(Loc(cur_));
    while (IsPunct('#') || IsPunct('%') || IsPunct('!') || IsPunct('*')) {
      if (IsPunct('%') || IsPunct('*')) drop = true;
      GBUF_RETURN_IF_ERROR(Advance());
    }
    if (cur_.type != Tok::kIdent || cur_.text[0] == '-' || cur_.text[0] == '+')
      return Unexpected("a node name");
    n.name = cur_.text;
    n.line = cur_.line;
    n.col = cur_.col;
    if (!drop && !Supported(n.name)) {
      if (KnownUnsupported(n.name))
        return Status(ErrorCode::kUnsupported,
                      "OpenSCAD node '" + n.name +
                          "' is not supported (hull, minkowski, offset, projection, surface, text, "
                          "resize, fill and roof have no exact CSG form here: render that part to a "
                          "mesh in OpenSCAD and import() it)",
                      Loc(cur_));
      return Status(ErrorCode::kUnsupported,
                    "unknown OpenSCAD node '" + n.name +
                        "' (a .csg file holds the flattened tree `openscad -o part.csg part.scad` "
                        "writes: multmatrix, cube, sphere, cylinder, polyhedron, linear_extrude, "
                        "rotate_extrude, polygon, circle, square, union, difference, intersection, "
                        "group, render, color, import)",
                    Loc(cur_));
    }
    GBUF_RETURN_IF_ERROR(Advance());
    GBUF_RETURN_IF_ERROR(Expect('(', "'(' after '" + n.name + "'"));
    while (!IsPunct(')')) {
      Arg a;
      if (cur_.type == Tok::kIdent && cur_.text != "true" && cur_.text != "false" && cur_.text != "undef" &&
          IdentStart(cur_.text[0]) && cur_.text != "inf" && cur_.text != "nan") {
        a.key = cur_.text;
        GBUF_RETURN_IF_ERROR(Advance());
        GBUF_RETURN_IF_ERROR(Expect('=', "'=' after argument name '" + a.key + "'"));
      }
      GBUF_RETURN_IF_ERROR(ParseValue(a.value, depth + 1));
      n.args.push_back(std::move(a));
      if (IsPunct(',')) {
        GBUF_RETURN_IF_ERROR(Advance());
      } else if (!IsPunct(')')) {
        return Unexpected("',' or ')' in the arguments of '" + n.name + "'");
      }
    }
    GBUF_RETURN_IF_ERROR(Advance());
    if (IsPunct(';')) return Advance();
    if (!IsPunct('{')) return Unexpected("';' or '{' after '" + n.name + "(...)'");
    const Token open = cur_;
    GBUF_RETURN_IF_ERROR(Advance());
    GBUF_RETURN_IF_ERROR(Statements(n.children, &open, drop, depth + 1));
    return Advance();  // the '}'
  }

  Status ParseValue(Value& v, int depth) {
    if (depth > kMaxDepth) return TooDeep(Loc(cur_));
    v.line = cur_.line;
    v.col = cur_.col;
    switch (cur_.type) {
      case Tok::kNumber:
        v.type = Value::Type::kNumber;
        v.num = cur_.num;
        return Advance();
      case Tok::kString:
        v.type = Value::Type::kString;
        v.str = cur_.text;
        return Advance();
      case Tok::kIdent: {
        const std::string& w = cur_.text;
        if (w == "true" || w == "false") {
          v.type = Value::Type::kBool;
          v.b = w == "true";
          return Advance();
        }
        if (w == "undef") return Advance();
        std::string bare = w;
        if (bare[0] == '-' || bare[0] == '+') bare.erase(0, 1);
        if (bare == "inf" || bare == "nan")
          return Status(ErrorCode::kNonFinite, "non-finite number '" + w + "'", Loc(cur_));
        return Unexpected("a value");
      }
      case Tok::kPunct:
        if (IsPunct('[')) {
          v.type = Value::Type::kVector;
          GBUF_RETURN_IF_ERROR(Advance());
          while (!IsPunct(']')) {
            Value item;
            GBUF_RETURN_IF_ERROR(ParseValue(item, depth + 1));
            v.items.push_back(std::move(item));
            if (IsPunct(',')) {
              GBUF_RETURN_IF_ERROR(Advance());
            } else if (!IsPunct(']')) {
              return Unexpected("',' or ']' in a vector");
            }
          }
          return Advance();
        }
        return Unexpected("a value");
      case Tok::kEnd:
        return Unexpected("a value");
    }
    return Unexpected("a value");
  }

  Lexer lex_;
  const std::string& file_;
  Token cur_;
};

// The named arguments of one node, positional ones named by OpenSCAD's parameter order. `undef`
// counts as absent. Arguments this reader does not use (convexity, slices, timestamp, ... and
// those newer OpenSCAD versions add) are ignored.
class Args {
 public:
  static Status Make(const ScadNode& n, const std::string& file, Args& out) {
    static const std::pair<std::string_view, std::vector<std::string_view>> kPositional[] = {
        {"multmatrix", {"m"}},
        {"cube", {"size", "center"}},
        {"sphere", {"r"}},
        {"cylinder", {"h", "r1", "r2", "center"}},
        {"polyhedron", {"points", "faces", "convexity"}},
        {"square", {"size", "center"}},
        {"circle", {"r"}},
        {"polygon", {"points", "paths", "convexity"}},
        {"linear_extrude", {"height"}},
        {"import", {"file"}},
        {"color", {"c", "alpha"}},
        {"colour", {"c", "alpha"}},
        {"render", {"convexity"}},
    };
    out.node_ = &n;
    out.file_ = &file;
    const std::vector<std::string_view>* names = nullptr;
    for (const auto& [node, list] : kPositional)
      if (node == n.name) names = &list;
    size_t positional = 0;
    for (const Arg& a : n.args) {
      std::string_view key = a.key;
      if (key.empty()) {
        if (!names || positional >= names->size())
          return Status(ErrorCode::kInvalidArgument, "too many unnamed arguments to '" + n.name + "'",
                        SourceLoc{file, a.value.line, a.value.col});
        key = (*names)[positional++];
      }
      if (a.value.type == Value::Type::kUndef) continue;
      out.named_.emplace_back(key, &a.value);
    }
    return {};
  }

  // The value of `key`, or nullptr; a repeated argument counts as its last value (as OpenSCAD).
  const Value* Get(std::string_view key) const {
    for (auto it = named_.rbegin(); it != named_.rend(); ++it)
      if (it->first == key) return it->second;
    return nullptr;
  }

  Status Error(const Value& v, std::string_view key, const std::string& what) const {
    return Status(ErrorCode::kInvalidArgument, node_->name + "(): '" + std::string(key) + "' must be " + what,
                  SourceLoc{*file_, v.line, v.col});
  }

  // Leaves `out` unchanged when the argument is absent.
  Status Number(std::string_view key, double& out) const {
    const Value* v = Get(key);
    if (!v) return {};
    if (v->type != Value::Type::kNumber) return Error(*v, key, "a number");
    out = v->num;
    return {};
  }
  Status Bool(std::string_view key, bool& out) const {
    const Value* v = Get(key);
    if (!v) return {};
    if (v->type != Value::Type::kBool) return Error(*v, key, "true or false");
    out = v->b;
    return {};
  }
  // A number (broadcast to all n) or a vector of n numbers.
  Status Numbers(std::string_view key, size_t n, double* out, bool scalarOk) const {
    const Value* v = Get(key);
    if (!v) return {};
    const std::string what = (scalarOk ? "a number or " : "") + VectorText(n);
    if (v->type == Value::Type::kNumber && scalarOk) {
      std::fill(out, out + n, v->num);
      return {};
    }
    return NumberVector(*v, key, n, out, what);
  }
  Status NumberVector(const Value& v, std::string_view key, size_t n, double* out,
                      const std::string& what) const {
    if (v.type != Value::Type::kVector || v.items.size() != n) return Error(v, key, what);
    for (size_t i = 0; i < n; ++i) {
      if (v.items[i].type != Value::Type::kNumber) return Error(v.items[i], key, what);
      out[i] = v.items[i].num;
    }
    return {};
  }
  Status Tessellation(double& fn, double& fa, double& fs) const {
    GBUF_RETURN_IF_ERROR(Number("$fn", fn));
    GBUF_RETURN_IF_ERROR(Number("$fa", fa));
    return Number("$fs", fs);
  }
  SourceLoc Loc(const Value& v) const { return SourceLoc{*file_, v.line, v.col}; }

  static std::string VectorText(size_t n) {
    return n == 2 ? "[x, y]" : n == 3 ? "[x, y, z]" : "a vector of " + std::to_string(n) + " numbers";
  }

 private:
  const ScadNode* node_ = nullptr;
  const std::string* file_ = nullptr;
  std::vector<std::pair<std::string_view, const Value*>> named_;
};

class ScadBuilder {
 public:
  explicit ScadBuilder(const std::string& file) : file_(file) {}

  Status Top(const std::vector<ScadNode>& nodes, CsgNode& out) {
    std::vector<CsgNode> kids(nodes.size());
    for (size_t i = 0; i < nodes.size(); ++i) GBUF_RETURN_IF_ERROR(Build3(nodes[i], kids[i]));
    out = Union3(std::move(kids), Affine3{}, SourceLoc{file_, 0, 0});
    return {};
  }

 private:
  SourceLoc Loc(const ScadNode& n) const { return SourceLoc{file_, n.line, n.col}; }

  Status Children3(const ScadNode& n, std::vector<CsgNode>& out) {
    out.resize(n.children.size());
    for (size_t i = 0; i < n.children.size(); ++i) GBUF_RETURN_IF_ERROR(Build3(n.children[i], out[i]));
    return {};
  }
  Status Children2(const ScadNode& n, std::vector<Shape2>& out) {
    out.resize(n.children.size());
    for (size_t i = 0; i < n.children.size(); ++i) GBUF_RETURN_IF_ERROR(Build2(n.children[i], out[i]));
    return {};
  }

  // multmatrix(m): rows of 4 (the fourth row may be left out); only affine matrices.
  Status Matrix(const ScadNode& n, const Args& a, Affine3& T) {
    const Value* m = a.Get("m");
    if (!m) return {};
    const std::string what = "a 4x4 matrix [[a, b, c, tx], [d, e, f, ty], [g, h, i, tz], [0, 0, 0, 1]]";
    if (m->type != Value::Type::kVector || (m->items.size() != 3 && m->items.size() != 4))
      return a.Error(*m, "m", what);
    double rows[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    for (size_t r = 0; r < m->items.size(); ++r)
      GBUF_RETURN_IF_ERROR(a.NumberVector(m->items[r], "m", 4, rows[r], what));
    if (rows[3][0] != 0 || rows[3][1] != 0 || rows[3][2] != 0 || rows[3][3] != 1)
      return Status(ErrorCode::kUnsupported,
                    "multmatrix with a projective last row (only affine transforms: [0, 0, 0, 1])", Loc(n));
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T.A(r, c) = rows[r][c];
      T.b[r] = rows[r][3];
    }
    return {};
  }

  Status Build3(const ScadNode& n, CsgNode& out) {
    Args a;
    GBUF_RETURN_IF_ERROR(Args::Make(n, file_, a));
    out = CsgNode{};
    out.loc = Loc(n);
    const std::string& k = n.name;
    if (k == "cube" || k == "sphere" || k == "cylinder" || k == "polyhedron" || k == "import" ||
        k == "polygon" || k == "circle" || k == "square") {
      if (!n.children.empty()) return Status(ErrorCode::kInvalidArgument, k + "() takes no children", Loc(n));
    }
    if (k == "cube") {
      out.kind = CsgNode::Kind::kBox;
      double s[3] = {1, 1, 1};
      GBUF_RETURN_IF_ERROR(a.Numbers("size", 3, s, true));
      out.size = {s[0], s[1], s[2]};
      return a.Bool("center", out.center);
    }
    if (k == "sphere") {
      out.kind = CsgNode::Kind::kSphere;
      out.r = 1;
      double d = 0;
      GBUF_RETURN_IF_ERROR(a.Number("r", out.r));
      if (a.Get("d")) {
        GBUF_RETURN_IF_ERROR(a.Number("d", d));
        out.r = d / 2;
      }
      return a.Tessellation(out.fn, out.fa, out.fs);
    }
    if (k == "cylinder") {
      // OpenSCAD's precedence: d1/r1 over d/r, diameters over radii.
      out.kind = CsgNode::Kind::kCylinder;
      double h = 1, r = 1, d = 0, r1 = 0, r2 = 0, d1 = 0, d2 = 0;
      GBUF_RETURN_IF_ERROR(a.Number("h", h));
      GBUF_RETURN_IF_ERROR(a.Number("r", r));
      GBUF_RETURN_IF_ERROR(a.Number("d", d));
      GBUF_RETURN_IF_ERROR(a.Number("r1", r1));
      GBUF_RETURN_IF_ERROR(a.Number("r2", r2));
      GBUF_RETURN_IF_ERROR(a.Number("d1", d1));
      GBUF_RETURN_IF_ERROR(a.Number("d2", d2));
      if (a.Get("d")) r = d / 2;
      out.h = h;
      out.r1 = a.Get("d1") ? d1 / 2 : a.Get("r1") ? r1 : r;
      out.r2 = a.Get("d2") ? d2 / 2 : a.Get("r2") ? r2 : r;
      GBUF_RETURN_IF_ERROR(a.Bool("center", out.center));
      return a.Tessellation(out.fn, out.fa, out.fs);
    }
    if (k == "polyhedron") return Polyhedron(n, a, out);
    if (k == "import") {
      const Value* f = a.Get("file");
      if (!f || f->type != Value::Type::kString || f->str.empty())
        return Status(ErrorCode::kInvalidArgument, "import() needs file = \"name\"", Loc(n));
      std::string ext = std::filesystem::path(f->str).extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (ext == ".dxf" || ext == ".svg")
        return Status(
            ErrorCode::kUnsupported,
            "import() of a 2-D " + ext.substr(1) + " file is not supported (only meshes: STL, OBJ, OFF, PLY)",
            Loc(n));
      out.kind = CsgNode::Kind::kPolyhedron;
      return ReadMeshLeaf(Resolve(file_, f->str), Loc(n), out.mesh);
    }
    if (k == "linear_extrude") {
      if (a.Get("file"))
        return Status(ErrorCode::kUnsupported, "linear_extrude(file = ...) of a DXF is not supported",
                      Loc(n));
      double twist = 0, sc[2] = {1, 1}, v[3] = {0, 0, 1};
      GBUF_RETURN_IF_ERROR(a.Number("twist", twist));
      GBUF_RETURN_IF_ERROR(a.Numbers("scale", 2, sc, true));
      GBUF_RETURN_IF_ERROR(a.Numbers("v", 3, v, false));
      const char* straight = " is not supported (only straight extrusions: twist = 0, scale = 1)";
      if (twist != 0)
        return Status(ErrorCode::kUnsupported, "linear_extrude with twist = " + Shortest(twist) + straight,
                      Loc(n));
      if (sc[0] != 1 || sc[1] != 1)
        return Status(
            ErrorCode::kUnsupported,
            "linear_extrude with scale = [" + Shortest(sc[0]) + ", " + Shortest(sc[1]) + "]" + straight,
            Loc(n));
      if (v[0] != 0 || v[1] != 0 || !(v[2] > 0))
        return Status(ErrorCode::kUnsupported,
                      "linear_extrude along a direction other than +Z (v) is not supported", Loc(n));
      out.kind = CsgNode::Kind::kLinearExtrude;
      out.h = 100;  // OpenSCAD's default height
      GBUF_RETURN_IF_ERROR(a.Number("height", out.h));
      GBUF_RETURN_IF_ERROR(a.Bool("center", out.center));
      GBUF_RETURN_IF_ERROR(a.Tessellation(out.fn, out.fa, out.fs));
      return Extruded(n, out);
    }
    if (k == "rotate_extrude") {
      if (a.Get("file"))
        return Status(ErrorCode::kUnsupported, "rotate_extrude(file = ...) of a DXF is not supported",
                      Loc(n));
      double angle = 360;
      GBUF_RETURN_IF_ERROR(a.Number("angle", angle));
      if (angle != 360)
        return Status(ErrorCode::kUnsupported,
                      "rotate_extrude with angle = " + Shortest(angle) +
                          " is not supported (only full revolutions, angle = 360)",
                      Loc(n));
      out.kind = CsgNode::Kind::kRotateExtrude;
      GBUF_RETURN_IF_ERROR(a.Tessellation(out.fn, out.fa, out.fs));
      return Extruded(n, out);
    }
    if (k == "polygon" || k == "circle" || k == "square")
      return Status(ErrorCode::kUnsupported,
                    "2-D object '" + k + "' outside linear_extrude/rotate_extrude (a part is 3-D)", Loc(n));
    std::vector<CsgNode> kids;
    GBUF_RETURN_IF_ERROR(Children3(n, kids));
    if (k == "difference") {
      out = Difference3(std::move(kids), Loc(n));
    } else if (k == "intersection") {
      out = Intersection3(std::move(kids), Loc(n));
    } else {  // multmatrix, union, group, render, color
      Affine3 T;
      if (k == "multmatrix") GBUF_RETURN_IF_ERROR(Matrix(n, a, T));
      out = Union3(std::move(kids), T, Loc(n));
    }
    return {};
  }

  // The 2-D children of an extrusion, as one shape; an extrusion of nothing is empty.
  Status Extruded(const ScadNode& n, CsgNode& out) {
    std::vector<Shape2> kids;
    GBUF_RETURN_IF_ERROR(Children2(n, kids));
    out.shape = Union2(std::move(kids), Eigen::Matrix2d::Identity(), Eigen::Vector2d::Zero());
    if (IsEmpty(out.shape)) {
      const SourceLoc loc = out.loc;
      out = CsgNode{};
      out.loc = loc;
    }
    return {};
  }

  Status Polyhedron(const ScadNode& n, const Args& a, CsgNode& out) {
    out.kind = CsgNode::Kind::kPolyhedron;
    const Value* pts = a.Get("points");
    const Value* faces = a.Get("faces");
    if (!faces) faces = a.Get("triangles");  // the pre-2014 name
    if (!pts || pts->type != Value::Type::kVector)
      return Status(ErrorCode::kInvalidArgument, "polyhedron() needs points = [[x, y, z], ...]", Loc(n));
    if (!faces || faces->type != Value::Type::kVector)
      return Status(ErrorCode::kInvalidArgument, "polyhedron() needs faces = [[i, j, k, ...], ...]", Loc(n));
    Mesh& m = out.mesh;
    m.vertices.resize(pts->items.size());
    for (size_t i = 0; i < pts->items.size(); ++i)
      GBUF_RETURN_IF_ERROR(
          a.NumberVector(pts->items[i], "points", 3, m.vertices[i].data(), "a list of [x, y, z]"));
    std::vector<int32_t> f;
    for (const Value& face : faces->items) {
      if (face.type != Value::Type::kVector) return a.Error(face, "faces", "a list of index lists");
      if (face.items.size() < 3)
        return Status(ErrorCode::kBadFace, "polyhedron face with fewer than 3 vertices", a.Loc(face));
      f.clear();
      // OpenSCAD lists faces clockwise seen from outside; reversed, they are counter-clockwise.
      for (auto it = face.items.rbegin(); it != face.items.rend(); ++it) {
        if (it->type != Value::Type::kNumber || it->num != std::floor(it->num) || it->num < 0 ||
            it->num >= static_cast<double>(m.vertices.size()))
          return Status(ErrorCode::kBadIndex,
                        "polyhedron face index must be a whole number in [0, " +
                            std::to_string(m.vertices.size()) + ")",
                        a.Loc(*it));
        f.push_back(static_cast<int32_t>(it->num));
      }
      TriangulateFace(m.vertices, f, m.triangles);
    }
    return {};
  }

  Status Build2(const ScadNode& n, Shape2& out) {
    Args a;
    GBUF_RETURN_IF_ERROR(Args::Make(n, file_, a));
    out = Shape2{};
    const std::string& k = n.name;
    if ((k == "polygon" || k == "circle" || k == "square") && !n.children.empty())
      return Status(ErrorCode::kInvalidArgument, k + "() takes no children", Loc(n));
    if (k == "circle") {
      out.kind = Shape2::Kind::kCircle;
      out.r = 1;
      double d = 0;
      GBUF_RETURN_IF_ERROR(a.Number("r", out.r));
      if (a.Get("d")) {
        GBUF_RETURN_IF_ERROR(a.Number("d", d));
        out.r = d / 2;
      }
      return a.Tessellation(out.fn, out.fa, out.fs);
    }
    if (k == "square") {
      double s[2] = {1, 1};
      bool center = false;
      GBUF_RETURN_IF_ERROR(a.Numbers("size", 2, s, true));
      GBUF_RETURN_IF_ERROR(a.Bool("center", center));
      const double x0 = center ? -s[0] / 2 : 0, y0 = center ? -s[1] / 2 : 0;
      out.kind = Shape2::Kind::kPolygon;
      out.loops = {{{x0, y0}, {x0 + s[0], y0}, {x0 + s[0], y0 + s[1]}, {x0, y0 + s[1]}}};
      return {};
    }
    if (k == "polygon") return Polygon(n, a, out);
    if (k == "multmatrix") {
      Affine3 T;
      GBUF_RETURN_IF_ERROR(Matrix(n, a, T));
      // A 2-D shape lies in z = 0 and OpenSCAD drops the z of the result, so only the upper-left
      // 2x2 block and (tx, ty) act on it; a matrix that moves z into x, y (or x, y into z: the
      // shape would leave its plane) has no 2-D meaning.
      if (T.A(0, 2) != 0 || T.A(1, 2) != 0 || T.A(2, 0) != 0 || T.A(2, 1) != 0)
        return Status(ErrorCode::kUnsupported,
                      "multmatrix that mixes z into a 2-D shape (rotate about X or Y, or a shear "
                      "with z, inside an extrusion)",
                      Loc(n));
      std::vector<Shape2> kids;
      GBUF_RETURN_IF_ERROR(Children2(n, kids));
      out = Union2(std::move(kids), T.A.topLeftCorner<2, 2>(), T.b.head<2>());
      return {};
    }
    if (k == "union" || k == "group" || k == "render" || k == "color" || k == "colour" || k == "difference" ||
        k == "intersection") {
      std::vector<Shape2> kids;
      GBUF_RETURN_IF_ERROR(Children2(n, kids));
      if (k == "difference")
        out = Difference2(std::move(kids));
      else if (k == "intersection")
        out = Intersection2(std::move(kids));
      else
        out = Union2(std::move(kids), Eigen::Matrix2d::Identity(), Eigen::Vector2d::Zero());
      return {};
    }
    return Status(
        ErrorCode::kInvalidArgument,
        "3-D object '" + k + "' inside an extrusion (linear_extrude and rotate_extrude take 2-D children)",
        Loc(n));
  }

  Status Polygon(const ScadNode& n, const Args& a, Shape2& out) {
    out.kind = Shape2::Kind::kPolygon;
    const Value* pts = a.Get("points");
    if (!pts || pts->type != Value::Type::kVector)
      return Status(ErrorCode::kInvalidArgument, "polygon() needs points = [[x, y], ...]", Loc(n));
    std::vector<Eigen::Vector2d> p(pts->items.size());
    for (size_t i = 0; i < p.size(); ++i)
      GBUF_RETURN_IF_ERROR(a.NumberVector(pts->items[i], "points", 2, p[i].data(), "a list of [x, y]"));
    const Value* paths = a.Get("paths");
    if (!paths) {
      if (p.size() >= 3) out.loops.push_back(std::move(p));
      return {};
    }
    if (paths->type != Value::Type::kVector) return a.Error(*paths, "paths", "a list of index lists");
    for (const Value& path : paths->items) {
      if (path.type != Value::Type::kVector) return a.Error(path, "paths", "a list of index lists");
      std::vector<Eigen::Vector2d> loop;
      for (const Value& i : path.items) {
        if (i.type != Value::Type::kNumber || i.num != std::floor(i.num) || i.num < 0 ||
            i.num >= static_cast<double>(p.size()))
          return Status(ErrorCode::kBadIndex,
                        "polygon path index must be a whole number in [0, " + std::to_string(p.size()) + ")",
                        a.Loc(i));
        loop.push_back(p[static_cast<size_t>(i.num)]);
      }
      if (loop.size() >= 3) out.loops.push_back(std::move(loop));  // OpenSCAD skips shorter paths too
    }
    return {};
  }

  const std::string& file_;
};

// =============================================================================================
// TOML
// =============================================================================================

struct Tess {
  double fn = 0, fa = 12, fs = 2;
};

class TomlBuilder {
 public:
  explicit TomlBuilder(const std::string& file) : file_(file) {}

  SourceLoc At(const toml::node& n) const {
    return SourceLoc{file_, static_cast<int>(n.source().begin.line),
                     static_cast<int>(n.source().begin.column)};
  }
  SourceLoc At(const toml::key& k) const {
    return SourceLoc{file_, static_cast<int>(k.source().begin.line),
                     static_cast<int>(k.source().begin.column)};
  }
  Status Bad(const toml::node& n, const std::string& path, const std::string& what) const {
    return Status(ErrorCode::kInvalidArgument, "'" + path + "' must be " + what, At(n));
  }
  Status Unknown(const toml::key& k, const std::string& path, const char* allowed) const {
    return Status(ErrorCode::kInvalidArgument, "unknown key '" + path + "' (" + allowed + ")", At(k));
  }

  Status Number(const toml::node& n, const std::string& path, double& out) const {
    const std::optional<double> v = n.value<double>();
    if (!v || n.is_boolean()) return Bad(n, path, "a number");
    if (!std::isfinite(*v))
      return Status(ErrorCode::kNonFinite, "'" + path + "' is not a finite number", At(n));
    out = *v;
    return {};
  }
  Status Positive(const toml::node& n, const std::string& path, double& out) const {
    GBUF_RETURN_IF_ERROR(Number(n, path, out));
    if (!(out > 0)) return Bad(n, path, "> 0");
    return {};
  }
  // An array of `count` numbers (or, with scalarOk, one number for all of them).
  Status Numbers(const toml::node& n, const std::string& path, size_t count, double* out,
                 bool scalarOk = false) const {
    const std::string what = std::string(scalarOk ? "a number or " : "") + Args::VectorText(count);
    if (scalarOk && (n.is_integer() || n.is_floating_point())) {
      GBUF_RETURN_IF_ERROR(Number(n, path, out[0]));
      std::fill(out + 1, out + count, out[0]);
      return {};
    }
    const toml::array* a = n.as_array();
    if (!a || a->size() != count) return Bad(n, path, what);
    for (size_t i = 0; i < count; ++i) {
      const toml::node& e = *a->get(i);
      if (!e.is_integer() && !e.is_floating_point()) return Bad(e, path, what);
      GBUF_RETURN_IF_ERROR(Number(e, path, out[i]));
    }
    return {};
  }
  Status Bool(const toml::node& n, const std::string& path, bool& out) const {
    const std::optional<bool> b = n.value<bool>();
    if (!b || !n.is_boolean()) return Bad(n, path, "true or false");
    out = *b;
    return {};
  }
  Status Tessellation(const std::string& key, const toml::node& v, const std::string& path, Tess& t) const {
    if (key == "fn") {
      GBUF_RETURN_IF_ERROR(Number(v, path, t.fn));
      if (t.fn < 0) return Bad(v, path, ">= 0");
      return {};
    }
    return Positive(v, path, key == "fa" ? t.fa : t.fs);
  }

  Status Node3(const toml::node& n, const std::string& path, Tess tess, CsgNode& out, int depth) const {
    if (depth > kMaxDepth) return TooDeep(At(n));
    static constexpr const char* kAllowed =
        "a node has one of box, sphere, cylinder, torus, linear_extrude, rotate_extrude, mesh, "
        "union, difference, intersection, and optionally center, translate, rotate, scale, fn, fa, fs";
    const toml::table* t = n.as_table();
    if (!t) return Bad(n, path, "a table (a CSG node: {box = [x, y, z]}, {union = [...]}, ...)");
    out = CsgNode{};
    out.loc = At(n);
    const toml::node* prim = nullptr;
    std::string primKey;
    const toml::node* centerNode = nullptr;
    bool center = false;
    double tr[3] = {0, 0, 0}, rot[3] = {0, 0, 0}, sc[3] = {1, 1, 1};
    for (auto&& [k, v] : *t) {
      const std::string key(k.str());
      const std::string kp = path + "." + key;
      if (key == "box" || key == "sphere" || key == "cylinder" || key == "torus" || key == "linear_extrude" ||
          key == "rotate_extrude" || key == "mesh" || key == "union" || key == "difference" ||
          key == "intersection") {
        if (prim)
          return Status(ErrorCode::kInvalidArgument,
                        "'" + path + "' has both '" + primKey + "' and '" + key + "' (one shape per node)",
                        At(k));
        prim = &v;
        primKey = key;
      } else if (key == "center") {
        GBUF_RETURN_IF_ERROR(Bool(v, kp, center));
        centerNode = &v;
      } else if (key == "translate") {
        GBUF_RETURN_IF_ERROR(Numbers(v, kp, 3, tr));
      } else if (key == "rotate") {
        if (v.is_integer() || v.is_floating_point()) {  // rotate = a: about Z, as OpenSCAD's rotate(a)
          GBUF_RETURN_IF_ERROR(Number(v, kp, rot[2]));
        } else {
          GBUF_RETURN_IF_ERROR(Numbers(v, kp, 3, rot));
        }
      } else if (key == "scale") {
        GBUF_RETURN_IF_ERROR(Numbers(v, kp, 3, sc, true));
        for (int i = 0; i < 3; ++i)
          if (sc[i] == 0) return Bad(v, kp, "non-zero");
      } else if (key == "fn" || key == "fa" || key == "fs") {
        GBUF_RETURN_IF_ERROR(Tessellation(key, v, kp, tess));
      } else {
        return Unknown(k, kp, kAllowed);
      }
    }
    if (!prim)
      return Status(ErrorCode::kInvalidArgument,
                    "'" + path + "' has no shape (" + std::string(kAllowed) + ")", At(n));
    if (centerNode && primKey != "box" && primKey != "cylinder" && primKey != "linear_extrude")
      return Bad(*centerNode, path + ".center",
                 "left out: it applies to box, cylinder and linear_extrude only");
    out.center = center;
    out.fn = tess.fn;
    out.fa = tess.fa;
    out.fs = tess.fs;
    const std::string pp = path + "." + primKey;
    const toml::node& v = *prim;
    if (primKey == "box") {
      out.kind = CsgNode::Kind::kBox;
      double s[3];
      GBUF_RETURN_IF_ERROR(Numbers(v, pp, 3, s, true));
      for (double x : s)
        if (!(x > 0)) return Bad(v, pp, "positive sizes");
      out.size = {s[0], s[1], s[2]};
    } else if (primKey == "sphere") {
      out.kind = CsgNode::Kind::kSphere;
      GBUF_RETURN_IF_ERROR(Positive(v, pp, out.r));
    } else if (primKey == "cylinder") {
      out.kind = CsgNode::Kind::kCylinder;
      GBUF_RETURN_IF_ERROR(Cylinder(v, pp, out));
    } else if (primKey == "torus") {
      out.kind = CsgNode::Kind::kTorus;
      const toml::table* tt = v.as_table();
      if (!tt) return Bad(v, pp, "a table {R = major radius, r = minor radius}");
      const toml::node *R = nullptr, *r = nullptr;
      for (auto&& [k2, v2] : *tt) {
        const std::string key(k2.str());
        if (key == "R")
          R = &v2;
        else if (key == "r")
          r = &v2;
        else
          return Unknown(k2, pp + "." + key, "a torus has R and r");
      }
      if (!R || !r) return Bad(v, pp, "a table {R = major radius, r = minor radius}");
      GBUF_RETURN_IF_ERROR(Positive(*R, pp + ".R", out.r1));
      GBUF_RETURN_IF_ERROR(Positive(*r, pp + ".r", out.r2));
    } else if (primKey == "linear_extrude" || primKey == "rotate_extrude") {
      const bool linear = primKey == "linear_extrude";
      out.kind = linear ? CsgNode::Kind::kLinearExtrude : CsgNode::Kind::kRotateExtrude;
      const char* what = linear ? "a table {h = height, shape = {...}}" : "a table {shape = {...}}";
      const toml::table* tt = v.as_table();
      if (!tt) return Bad(v, pp, what);
      const toml::node *h = nullptr, *shape = nullptr;
      for (auto&& [k2, v2] : *tt) {
        const std::string key(k2.str());
        if (key == "shape")
          shape = &v2;
        else if (key == "h" && linear)
          h = &v2;
        else
          return Unknown(k2, pp + "." + key,
                         linear ? "a linear_extrude has h and shape" : "a rotate_extrude has shape");
      }
      if (!shape || (linear && !h)) return Bad(v, pp, what);
      if (h) GBUF_RETURN_IF_ERROR(Positive(*h, pp + ".h", out.h));
      GBUF_RETURN_IF_ERROR(Node2(*shape, pp + ".shape", tess, out.shape, depth + 1));
    } else if (primKey == "mesh") {
      const std::optional<std::string> f = v.value<std::string>();
      if (!f || f->empty()) return Bad(v, pp, "a mesh file name (STL, OBJ, OFF, PLY)");
      out.kind = CsgNode::Kind::kPolyhedron;
      GBUF_RETURN_IF_ERROR(ReadMeshLeaf(Resolve(file_, *f), At(v), out.mesh));
    } else {
      out.kind = primKey == "union"        ? CsgNode::Kind::kUnion
                 : primKey == "difference" ? CsgNode::Kind::kDifference
                                           : CsgNode::Kind::kIntersection;
      const toml::array* arr = v.as_array();
      if (!arr) return Bad(v, pp, "an array of nodes");
      out.children.resize(arr->size());
      for (size_t i = 0; i < arr->size(); ++i)
        GBUF_RETURN_IF_ERROR(
            Node3(*arr->get(i), pp + "[" + std::to_string(i) + "]", tess, out.children[i], depth + 1));
    }
    // scale, then rotate, then translate (OpenSCAD's translate(t) rotate(r) scale(s) child).
    out.transform = Affine3::Translate(tr[0], tr[1], tr[2]) * Affine3::RotateDeg(rot[0], rot[1], rot[2]) *
                    Affine3::Scale(sc[0], sc[1], sc[2]);
    return {};
  }

  Status Cylinder(const toml::node& v, const std::string& pp, CsgNode& out) const {
    const char* what = "a table {h, r} or {h, r1, r2}";
    const toml::table* tt = v.as_table();
    if (!tt) return Bad(v, pp, what);
    const toml::node *h = nullptr, *r = nullptr, *r1 = nullptr, *r2 = nullptr;
    for (auto&& [k2, v2] : *tt) {
      const std::string key(k2.str());
      if (key == "h")
        h = &v2;
      else if (key == "r")
        r = &v2;
      else if (key == "r1")
        r1 = &v2;
      else if (key == "r2")
        r2 = &v2;
      else
        return Unknown(k2, pp + "." + key, "a cylinder has h and r, or h, r1 and r2");
    }
    if (!h || (r && (r1 || r2)) || (!r && !(r1 && r2))) return Bad(v, pp, what);
    GBUF_RETURN_IF_ERROR(Positive(*h, pp + ".h", out.h));
    if (r) {
      GBUF_RETURN_IF_ERROR(Positive(*r, pp + ".r", out.r1));
      out.r2 = out.r1;
      return {};
    }
    GBUF_RETURN_IF_ERROR(Number(*r1, pp + ".r1", out.r1));
    GBUF_RETURN_IF_ERROR(Number(*r2, pp + ".r2", out.r2));
    if (out.r1 < 0 || out.r2 < 0 || !(out.r1 > 0 || out.r2 > 0))
      return Bad(v, pp, "a cone with r1, r2 >= 0, not both 0");
    return {};
  }

  Status Node2(const toml::node& n, const std::string& path, Tess tess, Shape2& out, int depth) const {
    if (depth > kMaxDepth) return TooDeep(At(n));
    static constexpr const char* kAllowed =
        "a 2-D shape has one of circle, square, polygon, union, difference, intersection, and "
        "optionally center, translate, rotate, scale, fn, fa, fs";
    const toml::table* t = n.as_table();
    if (!t) return Bad(n, path, "a table (a 2-D shape: {circle = r}, {square = [x, y]}, ...)");
    out = Shape2{};
    const toml::node* prim = nullptr;
    std::string primKey;
    const toml::node* centerNode = nullptr;
    bool center = false;
    double tr[2] = {0, 0}, rot = 0, sc[2] = {1, 1};
    for (auto&& [k, v] : *t) {
      const std::string key(k.str());
      const std::string kp = path + "." + key;
      if (key == "circle" || key == "square" || key == "polygon" || key == "union" || key == "difference" ||
          key == "intersection") {
        if (prim)
          return Status(ErrorCode::kInvalidArgument,
                        "'" + path + "' has both '" + primKey + "' and '" + key + "' (one shape per node)",
                        At(k));
        prim = &v;
        primKey = key;
      } else if (key == "center") {
        GBUF_RETURN_IF_ERROR(Bool(v, kp, center));
        centerNode = &v;
      } else if (key == "translate") {
        GBUF_RETURN_IF_ERROR(Numbers(v, kp, 2, tr));
      } else if (key == "rotate") {
        GBUF_RETURN_IF_ERROR(Number(v, kp, rot));
      } else if (key == "scale") {
        GBUF_RETURN_IF_ERROR(Numbers(v, kp, 2, sc, true));
        for (int i = 0; i < 2; ++i)
          if (sc[i] == 0) return Bad(v, kp, "non-zero");
      } else if (key == "fn" || key == "fa" || key == "fs") {
        GBUF_RETURN_IF_ERROR(Tessellation(key, v, kp, tess));
      } else {
        return Unknown(k, kp, kAllowed);
      }
    }
    if (!prim)
      return Status(ErrorCode::kInvalidArgument,
                    "'" + path + "' has no shape (" + std::string(kAllowed) + ")", At(n));
    if (centerNode && primKey != "square")
      return Bad(*centerNode, path + ".center", "left out: it applies to square only");
    out.fn = tess.fn;
    out.fa = tess.fa;
    out.fs = tess.fs;
    const std::string pp = path + "." + primKey;
    const toml::node& v = *prim;
    if (primKey == "circle") {
      out.kind = Shape2::Kind::kCircle;
      GBUF_RETURN_IF_ERROR(Positive(v, pp, out.r));
    } else if (primKey == "square") {
      double s[2];
      GBUF_RETURN_IF_ERROR(Numbers(v, pp, 2, s, true));
      if (!(s[0] > 0 && s[1] > 0)) return Bad(v, pp, "positive sizes");
      const double x0 = center ? -s[0] / 2 : 0, y0 = center ? -s[1] / 2 : 0;
      out.kind = Shape2::Kind::kPolygon;
      out.loops = {{{x0, y0}, {x0 + s[0], y0}, {x0 + s[0], y0 + s[1]}, {x0, y0 + s[1]}}};
    } else if (primKey == "polygon") {
      out.kind = Shape2::Kind::kPolygon;
      GBUF_RETURN_IF_ERROR(Polygon(v, pp, out));
    } else {
      out.kind = primKey == "union"        ? Shape2::Kind::kUnion
                 : primKey == "difference" ? Shape2::Kind::kDifference
                                           : Shape2::Kind::kIntersection;
      const toml::array* arr = v.as_array();
      if (!arr) return Bad(v, pp, "an array of 2-D shapes");
      out.children.resize(arr->size());
      for (size_t i = 0; i < arr->size(); ++i)
        GBUF_RETURN_IF_ERROR(
            Node2(*arr->get(i), pp + "[" + std::to_string(i) + "]", tess, out.children[i], depth + 1));
    }
    // scale, then rotate, then translate; the rotation is RotateDeg's about Z (exact quarter turns).
    out.A =
        Affine3::RotateDeg(0, 0, rot).A.topLeftCorner<2, 2>() * Eigen::Vector2d(sc[0], sc[1]).asDiagonal();
    out.b = {tr[0], tr[1]};
    return {};
  }

  // polygon = [[x, y], ...] (one loop) or {points = [[x, y], ...], paths = [[i, ...], ...]}.
  Status Polygon(const toml::node& v, const std::string& pp, Shape2& out) const {
    const char* what = "[[x, y], ...] or {points = [[x, y], ...], paths = [[i, j, k, ...], ...]}";
    const toml::array* points = v.as_array();
    const toml::array* paths = nullptr;
    std::string pointsPath = pp, pathsPath = pp + ".paths";
    const toml::node* where = &v;
    if (const toml::table* tt = v.as_table()) {
      for (auto&& [k2, v2] : *tt) {
        const std::string key(k2.str());
        if (key == "points") {
          points = v2.as_array();
          if (!points) return Bad(v2, pp + ".points", "[[x, y], ...]");
          where = &v2;
        } else if (key == "paths") {
          paths = v2.as_array();
          if (!paths) return Bad(v2, pp + ".paths", "[[i, j, k, ...], ...]");
        } else {
          return Unknown(k2, pp + "." + key, "a polygon table has points and paths");
        }
      }
      pointsPath = pp + ".points";
    }
    if (!points) return Bad(v, pp, what);
    std::vector<Eigen::Vector2d> p(points->size());
    for (size_t i = 0; i < p.size(); ++i)
      GBUF_RETURN_IF_ERROR(Numbers(*points->get(i), pointsPath, 2, p[i].data()));
    if (!paths) {
      if (p.size() < 3) return Bad(*where, pointsPath, "at least 3 points");
      out.loops.push_back(std::move(p));
      return {};
    }
    for (const toml::node& path : *paths) {
      const toml::array* idx = path.as_array();
      if (!idx || idx->size() < 3) return Bad(path, pathsPath, "lists of at least 3 point indices");
      std::vector<Eigen::Vector2d> loop;
      for (const toml::node& i : *idx) {
        const std::optional<int64_t> k = i.value<int64_t>();
        if (!i.is_integer() || !k || *k < 0 || *k >= static_cast<int64_t>(p.size()))
          return Status(
              ErrorCode::kBadIndex,
              "'" + pathsPath + "' index must be a whole number in [0, " + std::to_string(p.size()) + ")",
              At(i));
        loop.push_back(p[static_cast<size_t>(*k)]);
      }
      out.loops.push_back(std::move(loop));
    }
    return {};
  }

 private:
  const std::string& file_;
};

}  // namespace

Expected<CsgTree> ParseOpenScadCsg(std::string_view text, const std::string& name) {
  std::vector<ScadNode> nodes;
  ScadParser parser(text, name);
  GBUF_RETURN_IF_ERROR(parser.Parse(nodes));
  CsgTree tree;
  tree.source = name;
  ScadBuilder builder(name);
  GBUF_RETURN_IF_ERROR(builder.Top(nodes, tree.root));
  return tree;
}

Expected<CsgTree> ParseCsgToml(std::string_view text, const std::string& name) {
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(name));
  } catch (const toml::parse_error& e) {
    return Status(
        ErrorCode::kSyntax, std::string(e.description()),
        SourceLoc{name, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)});
  }
  TomlBuilder b(name);
  const toml::table* part = nullptr;
  for (auto&& [k, v] : root) {
    if (k.str() != "part") return b.Unknown(k, std::string(k.str()), "a CSG file holds one [part] table");
    part = v.as_table();
    if (!part) return b.Bad(v, "part", "a table ([part])");
  }
  if (!part) return Status(ErrorCode::kInvalidArgument, "no [part] table", SourceLoc{name, 1, 1});
  CsgTree tree;
  tree.source = name;
  bool haveCsg = false;
  for (auto&& [k, v] : *part) {
    const std::string key(k.str());
    if (key == "csg") {
      GBUF_RETURN_IF_ERROR(b.Node3(v, "part.csg", Tess{}, tree.root, 0));
      haveCsg = true;
    } else if (key == "eps") {
      GBUF_RETURN_IF_ERROR(b.Number(v, "part.eps", tree.eps));
      if (tree.eps < 0) return b.Bad(v, "part.eps", ">= 0");
    } else {
      return b.Unknown(k, "part." + key, "[part] has csg and eps");
    }
  }
  if (!haveCsg) return Status(ErrorCode::kInvalidArgument, "[part] has no 'csg' node", b.At(*part));
  return tree;
}

Expected<CsgTree> ReadCsg(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".csg" && ext != ".toml")
    return Status(ErrorCode::kUnknownFormat,
                  "CSG files end in .csg (OpenSCAD's export) or .toml, not '" + ext + "'", SourceLoc{path});
  auto bytes = ReadFileBytes(path);
  if (!bytes) return bytes.status();
  Expected<CsgTree> tree = ext == ".csg" ? ParseOpenScadCsg(*bytes, path) : ParseCsgToml(*bytes, path);
  if (!tree) return tree;
  GBUF_RETURN_IF_ERROR(ValidateCsg(*tree));
  return tree;
}

}  // namespace gbuf
