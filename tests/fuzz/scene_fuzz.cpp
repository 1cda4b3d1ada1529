// libFuzzer target for the render scene files (TOML: camera, objects with meshes, CSG parts and
// textures, lights, settings). The bytes are the file; a mesh or texture it names is looked up in
// the fuzzer's own folder (empty: a named file that is missing must be an error naming it). Any
// bytes must give a scene or a Status naming the file — no crash, no hang, no sanitizer report —
// and a scene that loads must be one the renderer can take: a camera with a positive resolution,
// finite vertices, lights and materials within their documented ranges.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "render/scene_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = render::ParseScene(text, "fuzz.toml", fuzz::Dir().string());
  if (!r.ok()) {
    FUZZ_CHECK(!r.status().ToString().empty(), "an error says what is wrong");
    FUZZ_CHECK(r.status().ToString().find("fuzz.toml") != std::string::npos ||
                   !r.status().loc().file.empty(),
               "an error names the file: " + r.status().ToString());
    return 0;
  }
  const render::Scene& s = *r;
  FUZZ_CHECK(s.camera.width > 0 && s.camera.height > 0, "a camera with pixels");
  for (const render::Object& o : s.objects) {
    for (const auto& v : o.mesh.vertices) FUZZ_CHECK(v.allFinite(), "finite vertices in " + o.name);
    const render::Material& m = o.material;
    FUZZ_CHECK((m.diffuse >= 0).all() && (m.diffuse <= 1).all(), "albedo in [0, 1] in " + o.name);
    FUZZ_CHECK((m.specular >= 0).all() && (m.specular <= 1).all(), "specular in [0, 1] in " + o.name);
    FUZZ_CHECK(m.exponent >= 0 && m.exponent <= render::kMaxPhongExponent, "a Phong exponent in range");
  }
  for (const render::Light& l : s.lights) {
    FUZZ_CHECK(l.position.allFinite() && l.a.allFinite() && l.b.allFinite(), "finite light geometry");
    FUZZ_CHECK((l.intensity >= 0).all() && (l.radiance >= 0).all() && l.intensity.allFinite() && l.radiance.allFinite(),
               "light powers finite and not negative");
    for (const auto& v : l.vertices) FUZZ_CHECK(v.allFinite(), "finite area light vertices");
  }
  return 0;
}
