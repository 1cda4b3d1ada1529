#include "preview_cmd.h"

#include <cstdio>
#include <limits>

#include "gbuf/gbuffer.h"
#include "gbuf/image_io.h"
#include "jobs/part.h"
#include "render/preview.h"
#include "render/scene.h"

namespace app {

namespace {

int FailStatus(const gbuf::Status& s) { return Fail(s.ToString()); }

bool EndsWith(const std::string& s, const std::string& e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

// The part as triangles: a mesh as loaded (holes capped unless kept), a CSG tree meshed by CGAL
// at 96 fragments per circle, or a saved stock (`stock` plane of an EXR) as a closed height field.
gbuf::Expected<gbuf::Mesh> PartMesh(const PartArgs& a) {
  if (EndsWith(a.path, ".exr")) {
    auto z = gbuf::ReadPlaneExr(a.path, "stock");
    if (!z) return z.status();
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (double v : z->values())
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    if (!(hi >= lo)) return gbuf::Status{gbuf::ErrorCode::kEmptyRegion, "the stock has no finite height", gbuf::SourceLoc{a.path}};
    // A base below the lowest point, as thick as a tenth of the relief (at least 1 mm).
    return render::HeightfieldSolid(*z, lo - std::max(1.0, 0.1 * (hi - lo)), gbuf::kNoHit);
  }
  auto part = jobs::LoadPart(a.path, a.Placement(), !a.keepHoles, a.iso);
  if (!part) return part.status();
  for (const auto& w : part->warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", a.path.c_str(), w.c_str());
  if (part->kind == jobs::PartKind::kVolume)
    return gbuf::Status{gbuf::ErrorCode::kUnsupported,
                        "a photo preview needs triangles and a volume part has none (mesh its iso-surface first)",
                        gbuf::SourceLoc{a.path}};
  jobs::ExactMesh em;
  GBUF_RETURN_IF_ERROR(jobs::MakeExactMesh(*part, 96, em));
  return *em.mesh;
}

int RunPhotoPreview(const PreviewArgs& a) {
  if (std::string e = CheckRenderArgs(a.render); !e.empty()) return Fail(e);
  render::PreviewOptions o = render::DefaultPreviewOptions();
  if (a.light == "panel") {
    o.light = render::PreviewLight::kPanel;
  } else if (a.light == "tube") {
    o.light = render::PreviewLight::kTube;
  } else if (a.light == "point") {
    o.light = render::PreviewLight::kPoint;
  } else {
    return Fail("--light must be 'panel', 'tube' or 'point', got '" + a.light + "'");
  }
  int w = 0, h = 0;
  char tail = 0;
  const std::string size = a.size.empty() ? "800x600" : a.size;
  if (std::sscanf(size.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 1 || h < 1 || w > 16384 || h > 16384)
    return Fail("--size must be WIDTHxHEIGHT in pixels (1..16384), got '" + size + "'");
  o.width = w;
  o.height = h;
  if (!std::isfinite(a.azimuthDeg) || !(a.elevationDeg > -90 && a.elevationDeg < 90))
    return Fail("--azimuth must be finite and --elevation in (-90, 90) degrees");
  o.azimuthDeg = a.azimuthDeg;
  o.elevationDeg = a.elevationDeg;
  o.fill = a.fillLight;
  o.floor = !a.noFloor;
  auto mesh = PartMesh(a.part);
  if (!mesh) return FailStatus(mesh.status());
  auto scene = render::PreviewScene(*mesh, o);
  if (!scene) return FailStatus(scene.status());
  return RenderAndWrite(*scene, a.render, a.part.path);
}

}  // namespace

int RunPreview(const PreviewArgs& a) {
  if (a.style == "npr") return RunPreviewNpr(a);
  if (a.style == "photo") return RunPhotoPreview(a);
  return Fail("--style must be 'npr' or 'photo', got '" + a.style + "'");
}

}  // namespace app
