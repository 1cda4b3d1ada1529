// TextCursor: whitespace-separated tokens with 1-based line:column, for the text mesh readers.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "gbuf/base/status.h"

namespace gbuf::detail {

struct Token {
  std::string_view text;
  int line = 0, column = 0;
};

class TextCursor {
 public:
  TextCursor(std::string_view data, std::string file) : data_(data), file_(std::move(file)) {}

  // Skips spaces, tabs, CR and (when allowed) newlines. `comment` starts a comment to line end.
  void SkipSpace(bool crossLines = true, char comment = '\0') {
    while (pos_ < data_.size()) {
      const char c = data_[pos_];
      if (c == '\n') {
        if (!crossLines) return;
        ++pos_;
        ++line_;
        lineStart_ = pos_;
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos_;
      } else if (comment != '\0' && c == comment) {
        while (pos_ < data_.size() && data_[pos_] != '\n') ++pos_;
      } else {
        return;
      }
    }
  }

  bool AtEnd() { return pos_ >= data_.size(); }
  bool AtLineEnd() const { return pos_ >= data_.size() || data_[pos_] == '\n'; }

  // Next token, or an empty token at end of input (or of line, when !crossLines).
  Token Next(bool crossLines = true, char comment = '\0') {
    SkipSpace(crossLines, comment);
    Token t{{}, line_, Column()};
    const size_t start = pos_;
    while (pos_ < data_.size()) {
      const char c = data_[pos_];
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v') break;
      if (comment != '\0' && c == comment) break;
      ++pos_;
    }
    t.text = data_.substr(start, pos_ - start);
    return t;
  }

  // The rest of the current line (without the newline), trimmed; moves to the next line.
  std::string_view RestOfLine() {
    const size_t start = pos_;
    while (pos_ < data_.size() && data_[pos_] != '\n') ++pos_;
    std::string_view s = data_.substr(start, pos_ - start);
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
      s.remove_suffix(1);
    return s;
  }

  // Moves to the end of the current line (the newline stays next).
  void SkipLine() {
    while (pos_ < data_.size() && data_[pos_] != '\n') ++pos_;
  }

  // Moves past the end of the current line, newline included.
  void NextLine() {
    SkipLine();
    if (pos_ < data_.size()) {
      ++pos_;
      ++line_;
      lineStart_ = pos_;
    }
  }

  int line() const { return line_; }
  int Column() const { return static_cast<int>(pos_ - lineStart_) + 1; }
  size_t pos() const { return pos_; }
  std::string_view data() const { return data_; }
  const std::string& file() const { return file_; }

  SourceLoc Loc(const Token& t) const { return SourceLoc{file_, t.line, t.column}; }
  SourceLoc Here() const { return SourceLoc{file_, line_, Column()}; }

  Status Error(ErrorCode code, const Token& t, std::string msg) const {
    return Status(code, std::move(msg), Loc(t));
  }

 private:
  std::string_view data_;
  std::string file_;
  size_t pos_ = 0;
  int line_ = 1;
  size_t lineStart_ = 0;
};

// Parses a whole token as a double (a leading '+' allowed). NaN/inf parse: callers check.
inline bool ParseDouble(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

inline bool ParseInt(std::string_view s, int64_t& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

inline std::string Quote(std::string_view s) {
  if (s.empty()) return "end of input";
  std::string q = "'";
  q.append(s.substr(0, 40));
  if (s.size() > 40) q += "...";
  return q + "'";
}

inline bool IEquals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    char x = a[i], y = b[i];
    if (x >= 'A' && x <= 'Z') x = static_cast<char>(x - 'A' + 'a');
    if (y >= 'A' && y <= 'Z') y = static_cast<char>(y - 'A' + 'a');
    if (x != y) return false;
  }
  return true;
}

}  // namespace gbuf::detail
