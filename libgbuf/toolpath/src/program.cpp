#include "toolpath/program.h"

namespace toolpath {

std::string Program::Text() const {
  std::string s;
  size_t n = 0;
  for (const auto& l : lines) n += l.size() + 1;
  s.reserve(n);
  for (const auto& l : lines) {
    s += l;
    s += '\n';
  }
  return s;
}

}  // namespace toolpath
