// libFuzzer target for the CSG readers: OpenSCAD's .csg export (first byte even) and the TOML
// form (odd). Any bytes must give a tree or a Status with file:line:col — no crash, no hang, no
// sanitizer report. A tree that parses and validates renders: its bounds are finite (or empty),
// and the ray intervals at sample points inside them are sorted, disjoint and finite, the
// property every depth plane is built on.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "gbuf/csg.h"
#include "gbuf/csg_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const bool toml = data[0] & 1;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  // The name sits in the fuzzer's own folder: import()/mesh leaves resolve there.
  const std::string name = (fuzz::Dir() / (toml ? "part.toml" : "part.csg")).string();
  auto r = toml ? gbuf::ParseCsgToml(text, name) : gbuf::ParseOpenScadCsg(text, name);
  if (!r.ok()) {
    FUZZ_CHECK(r.status().loc().line >= 1, "a syntax or value error names its line: " + r.status().ToString());
    return 0;
  }
  if (!gbuf::ValidateCsg(*r).ok()) return 0;
  const gbuf::Bbox3 b = gbuf::CsgBounds(*r);
  if (b.empty) return 0;
  FUZZ_CHECK(b.min.allFinite() && b.max.allFinite(), "finite bounds");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const double x = b.min.x() + (b.max.x() - b.min.x()) * (0.1 + 0.4 * i);
      const double y = b.min.y() + (b.max.y() - b.min.y()) * (0.1 + 0.4 * j);
      const auto iv = gbuf::CsgIntervalsAt(*r, x, y);
      double last = -INFINITY;
      for (const auto& [lo, hi] : iv) {
        FUZZ_CHECK(std::isfinite(lo) && std::isfinite(hi), "finite interval");
        FUZZ_CHECK(lo <= hi && lo >= last, "sorted, disjoint intervals");
        last = hi;
      }
    }
  return 0;
}
