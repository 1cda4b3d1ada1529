#include "postproc/dialect.h"

namespace postproc {

namespace {

std::vector<Dialect> Make() {
  std::vector<Dialect> v;
  {
    Dialect d;
    d.name = "grbl";
    d.description = "grbl 1.1 (hobby mills and routers): no M6, 80-character lines";
    d.preamble = {"G21 G90 G17 G94"};
    d.toolChange = ToolChangeStyle::kCommentOnly;
    d.decimalsMm = 4;
    // grbl 1.1 LINE_BUFFER_SIZE is 80 bytes including the terminator.
    d.maxLineLength = 79;
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "linuxcnc";
    d.description = "LinuxCNC 2.9: T M6 with G43, G64 path blending";
    // G40 cutter compensation off, G49 tool length offset off, G80 canned cycles off, then a
    // blending tolerance far below the path's own tolerance so the controller does not round
    // corners by more than the path was computed to.
    d.preamble = {"G21 G90 G17 G94 G40 G49 G80", "G64 P0.002"};
    d.toolChange = ToolChangeStyle::kM6WithG43;
    v.push_back(d);
  }
  return v;
}

const std::vector<Dialect>& All() {
  static const std::vector<Dialect> kAll = Make();
  return kAll;
}

}  // namespace

const Dialect* FindDialect(std::string_view name) {
  for (const Dialect& d : All())
    if (d.name == name) return &d;
  return nullptr;
}

std::vector<std::string> DialectNames() {
  std::vector<std::string> n;
  for (const Dialect& d : All()) n.push_back(d.name);
  return n;
}

}  // namespace postproc
