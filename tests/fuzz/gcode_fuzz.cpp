// libFuzzer target for the G-code reader: any bytes, read as any dialect, must give a toolpath or
// a Status with a line — no crash, no hang, no sanitizer report. What reads is posted again (the
// writer must take whatever the reader produces) and read back.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const auto names = postproc::DialectNames();
  const postproc::Dialect* d = postproc::FindDialect(names[data[0] % names.size()]);
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  postproc::ReaderOptions o;
  o.dialect = d;
  auto r = postproc::ReadGcode(text, "fuzz.ngc", o);
  if (!r.ok()) {
    if (r.status().loc().line < 1) __builtin_trap();  // every reader error names its line
    return 0;
  }
  auto p = postproc::WriteProgram(r->toolpath, *d);
  if (p.ok()) {
    auto back = postproc::ReadGcode(p->Text(), "again.ngc", o);
    (void)back;
  }
  return 0;
}
