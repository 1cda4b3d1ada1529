// G-code dialects as data: what differs between controllers, declared, not coded.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace postproc {

enum class CommentStyle { kParens, kSemicolon };
enum class ToolChangeStyle {
  kM6WithG43,    // "T1 M6" then "G43 H1" (LinuxCNC, Fanuc, Haas)
  kCommentOnly,  // grbl 1.1 has no M6 (error:20): a comment naming the tool
};

struct Dialect {
  std::string name;         // the --dialect value
  std::string description;  // one line for --help
  std::vector<std::string> preamble;  // modal set-up after the header comments
  std::string programEnd = "M30";
  bool percentMarkers = false;        // "%" as first and last line
  bool lineNumbers = false;
  int lineNumberStep = 10;
  CommentStyle comments = CommentStyle::kParens;
  ToolChangeStyle toolChange = ToolChangeStyle::kM6WithG43;
  int decimalsMm = 4;      // X Y Z I J K
  int decimalsFeed = 1;    // F, mm/min
  int decimalsRpm = 0;     // S
  int decimalsSeconds = 3; // G4 P
  int maxLineLength = 256; // characters, newline excluded
};

// The built-in dialects: "grbl" (1.1) and "linuxcnc" (2.9). nullptr for an unknown name.
const Dialect* FindDialect(std::string_view name);
std::vector<std::string> DialectNames();

}  // namespace postproc
