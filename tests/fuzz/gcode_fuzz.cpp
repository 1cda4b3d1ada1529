// libFuzzer target for the G-code reader and writer: any bytes, read as any dialect, must give a
// toolpath or a Status with a line — no crash, no hang, no sanitizer report. The round trip is
// asserted: a toolpath the reader accepts is written in the same dialect (the writer takes
// whatever the reader produces, or refuses it with a message), the program is read back, and the
// read-back motions end where the writer says they do (Program::said), move by move, within half
// a unit of the dialect's last digit, and where the input ended.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "fuzz_util.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"

namespace {

// End points of the motion moves (rapid, feed, arc, drill), in order.
std::vector<toolpath::Point3> MotionEnds(const toolpath::Toolpath& tp) {
  std::vector<toolpath::Point3> ends;
  const std::vector<toolpath::Point3> pos = tp.Positions();
  for (size_t k = 0; k < tp.size(); ++k)
    if (toolpath::IsMotion(tp.moves()[k])) ends.push_back(pos[k]);
  return ends;
}

bool Near(const toolpath::Point3& a, const toolpath::Point3& b, double tol) {
  return std::abs(a.x - b.x) <= tol && std::abs(a.y - b.y) <= tol && std::abs(a.z - b.z) <= tol;
}

std::string Str(const toolpath::Point3& p) {
  return std::to_string(p.x) + "," + std::to_string(p.y) + "," + std::to_string(p.z);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const auto names = postproc::DialectNames();
  const postproc::Dialect* d = postproc::FindDialect(names[data[0] % names.size()]);
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  postproc::ReaderOptions o;
  o.dialect = d;
  auto r = postproc::ReadGcode(text, "fuzz.ngc", o);
  if (!r.ok()) {
    FUZZ_CHECK(r.status().loc().line >= 1, "every reader error names its line: " + r.status().ToString());
    return 0;
  }
  auto p = postproc::WriteProgram(r->toolpath, *d);
  if (!p.ok()) {
    FUZZ_CHECK(!p.status().message().empty(), "a refusal says why");
    return 0;
  }
  postproc::ReaderOptions o2 = o;
  o2.start = r->toolpath.start();
  auto back = postproc::ReadGcode(p->Text(), "again.ngc", o2);
  FUZZ_CHECK(back.ok(), (back.ok() ? std::string() : back.status().ToString()) + "\n" + p->Text());
  const std::vector<toolpath::Point3> said = MotionEnds(p->said.path);
  const std::vector<toolpath::Point3> got = MotionEnds(back->toolpath);
  FUZZ_CHECK(said.size() == got.size(), std::to_string(said.size()) + " motions said, " +
                                            std::to_string(got.size()) + " read back\n" + p->Text());
  // Half a unit of the last digit (mm output), with room for the binary representation.
  const double tol = 0.5 * std::pow(10.0, -d->decimalsMm) * (1 + 1e-9) + 1e-9;
  for (size_t k = 0; k < said.size(); ++k)
    FUZZ_CHECK(Near(said[k], got[k], tol + 1e-12 * std::abs(said[k].x + said[k].y + said[k].z)),
               "motion " + std::to_string(k) + ": said " + Str(said[k]) + ", read " + Str(got[k]));
  const std::vector<toolpath::Point3> in = MotionEnds(r->toolpath);
  if (!in.empty() && !got.empty()) {
    const toolpath::Point3 a = in.back(), b = got.back();
    FUZZ_CHECK(Near(a, b, tol + 1e-12 * (std::abs(a.x) + std::abs(a.y) + std::abs(a.z))),
               "the program ends where the input did: " + Str(a) + " vs " + Str(b));
  }
  return 0;
}
