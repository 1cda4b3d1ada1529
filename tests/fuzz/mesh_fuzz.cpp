// libFuzzer target for the mesh readers (STL ASCII/binary, OBJ, OFF, PLY ASCII/binary): any
// bytes, any format, must give a mesh or a Status — no crash, no hang, no sanitizer report.
// The first byte picks the reader, as the file extension would. A mesh that loads is usable
// (indices in range, coordinates finite), and it round-trips: written as OFF text with 17
// significant digits and read again, it gives the same vertices and triangles bit for bit.
#include <cinttypes>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "gbuf/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const gbuf::MeshFormat formats[] = {gbuf::MeshFormat::kAuto, gbuf::MeshFormat::kStl, gbuf::MeshFormat::kObj,
                                      gbuf::MeshFormat::kOff, gbuf::MeshFormat::kPly};
  const gbuf::MeshFormat f = formats[data[0] % 5];
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto r = gbuf::ParseMesh(bytes, "fuzz", f);
  if (!r.ok()) {
    FUZZ_CHECK(!r.status().message().empty(), "an error says what is wrong");
    return 0;
  }
  const gbuf::Mesh& m = r->mesh;
  FUZZ_CHECK(!m.triangles.empty(), "a mesh that loads has a triangle");
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k)
      FUZZ_CHECK(t[k] >= 0 && static_cast<size_t>(t[k]) < m.vertices.size(), "index in range");
  for (const auto& v : m.vertices) FUZZ_CHECK(v.allFinite(), "finite vertex");
  (void)gbuf::AnalyzeMesh(m);

  std::string off = "OFF\n" + std::to_string(m.vertices.size()) + " " + std::to_string(m.triangles.size()) + " 0\n";
  char buf[128];
  for (const auto& v : m.vertices) {
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", v.x(), v.y(), v.z());
    off += buf;
  }
  for (const auto& t : m.triangles) {
    std::snprintf(buf, sizeof buf, "3 %" PRId32 " %" PRId32 " %" PRId32 "\n", static_cast<int32_t>(t[0]),
                  static_cast<int32_t>(t[1]), static_cast<int32_t>(t[2]));
    off += buf;
  }
  auto back = gbuf::ParseMesh(off, "again.off", gbuf::MeshFormat::kOff);
  FUZZ_CHECK(back.ok(), back.ok() ? "" : back.status().ToString());
  FUZZ_CHECK(back->mesh.vertices.size() == m.vertices.size(), "vertex count survives");
  FUZZ_CHECK(back->mesh.triangles.size() == m.triangles.size(), "triangle count survives");
  for (size_t i = 0; i < m.vertices.size(); ++i)
    FUZZ_CHECK(back->mesh.vertices[i] == m.vertices[i], "vertex " + std::to_string(i) + " bit for bit");
  for (size_t i = 0; i < m.triangles.size(); ++i)
    FUZZ_CHECK(back->mesh.triangles[i] == m.triangles[i], "triangle " + std::to_string(i));
  return 0;
}
