// libFuzzer target for the mesh readers: any bytes, any format, must give a mesh or a Status —
// no crash, no hang, no sanitizer report. Build and run: see README "Developers".
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "gbuf/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  // The first byte picks the reader, as the file extension would.
  const gbuf::MeshFormat formats[] = {gbuf::MeshFormat::kAuto, gbuf::MeshFormat::kStl, gbuf::MeshFormat::kObj,
                                      gbuf::MeshFormat::kOff, gbuf::MeshFormat::kPly};
  const gbuf::MeshFormat f = formats[data[0] % 5];
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto r = gbuf::ParseMesh(bytes, "fuzz", f);
  if (r.ok()) {
    // A mesh that loads is usable: every index is in range, every coordinate finite.
    for (const auto& t : r->mesh.triangles)
      for (int k = 0; k < 3; ++k)
        if (t[k] < 0 || static_cast<size_t>(t[k]) >= r->mesh.vertices.size()) __builtin_trap();
    for (const auto& v : r->mesh.vertices)
      if (!v.allFinite()) __builtin_trap();
    (void)gbuf::AnalyzeMesh(r->mesh);
  }
  return 0;
}
