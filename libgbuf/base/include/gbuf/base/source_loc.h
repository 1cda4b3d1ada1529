// SourceLoc: where in a text input something happened (file:line:column, 1-based).
#pragma once

#include <string>

namespace gbuf {

struct SourceLoc {
  std::string file;  // path as the user gave it; empty when not from a file
  int line = 0;      // 1-based; 0 = whole file
  int column = 0;    // 1-based; 0 = whole line

  bool empty() const { return file.empty() && line == 0; }

  std::string ToString() const {
    std::string s = file.empty() ? std::string("<input>") : file;
    // Appended piecewise: GCC 12 warns falsely (-Wrestrict, PR105329) on ":" + std::to_string().
    if (line > 0) {
      s += ':';
      s += std::to_string(line);
      if (column > 0) {
        s += ':';
        s += std::to_string(column);
      }
    }
    return s;
  }
};

}  // namespace gbuf
