#include "render/scene_io.h"

#include <toml++/toml.h>

#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <optional>
#include <set>

#include "gbuf/csg.h"
#include "gbuf/csg_io.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/file_io.h"
#include "gbuf/mesh_io.h"
#include "render/image_io.h"
#include "render/light_clip.h"

namespace render {

const std::vector<SceneKey>& SceneKeys() {
  // One line per key; the reader refuses a key that is not here (CheckKeys), and `gbcam keys`
  // writes docs/keys.md from this table. Units: the scene's own (the camera and meshes share them).
  // clang-format off
  static const std::vector<SceneKey> kKeys = {
      {"scene", "render", "", "defaults below", "table", "[render]: how the image is computed"},
      {"scene", "camera", "", "(required)", "table", "[camera]"},
      {"scene", "object", "", "(at least one)", "array of tables", "[[object]]: the things seen and casting shadows"},
      {"scene", "light", "", "(at least one)", "array of tables", "[[light]]"},
      {"render", "mode", "", "exact", "exact | mc:N (N in [1, 1048576])", "exact soft shadows (light clipping, closed forms) or N stratified Monte Carlo light samples per shaded point"},
      {"render", "aa", "", "exact", "exact | ss:N (N a square in [1, 256]) | K (integer in [1, 16])", "anti-aliasing: the cross scan buffer's exact coverage, or N (K x K) sub-samples per pixel"},
      {"render", "filter", "", "box", "box | tent", "pixel filter of aa = exact (tent: (1-|dx|)(1-|dy|) over 2 x 2 pixels)"},
      {"render", "shadow_resolution", "px", "0 (automatic)", "[0, 8192]", "exact: pixels per side of each cube face of a point light's view"},
      {"render", "exposure", "stops", "0", "any finite", "PNG only: the linear value times 2^exposure before the sRGB curve"},
      {"render", "background", "radiance", "0", "number or [r, g, b]", "radiance where no object is seen"},
      {"render", "buffer", "", "true", "true | false", "false: every polygon is a shadow candidate (the ray-oriented buffer's baseline)"},
      {"camera", "type", "", "perspective", "perspective | ortho", "projection"},
      {"camera", "eye", "units", "(required)", "[x, y, z]", "where the camera is"},
      {"camera", "target", "units", "(required)", "[x, y, z], != eye", "the point seen at the image centre"},
      {"camera", "up", "", "[0, 0, 1]", "[x, y, z], not along the view", "the direction that is up in the image"},
      {"camera", "fov_deg", "deg", "(required for perspective)", "(0, 180)", "perspective: the full angle across the image width"},
      {"camera", "width", "units", "(required for ortho)", "> 0", "ortho: the view's width"},
      {"camera", "resolution", "px", "(required)", "[w, h], each in [1, 16384]", "image size"},
      {"object", "name", "", "the mesh file, else object N", "text", "the object's name in messages"},
      {"object", "mesh", "", "(mesh or vertices + triangles)", "path", "a mesh (STL, OBJ, OFF, PLY) or a CSG part (.csg, .toml: meshed by CGAL), relative to the scene file"},
      {"object", "fn", "", "64", "[3, 1000]", "CSG parts: fragments per circle of their mesh"},
      {"object", "vertices", "units", "(mesh or vertices + triangles)", "[[x, y, z], ...]", "an inline mesh's vertices"},
      {"object", "triangles", "", "(with vertices)", "[[i, j, k], ...], 0-based", "an inline mesh's triangles"},
      {"object", "uv", "", "none", "[[u, v], ...], one per vertex", "texture coordinates of an inline mesh"},
      {"object", "texture", "", "none", "path (needs uv)", "an image multiplying diffuse or constant"},
      {"object", "transform", "", "identity", "table (below) or 3x4 / 4x4 row-major matrix", "placement of the object"},
      {"object", "diffuse", "albedo", "0.8", "number or [r, g, b] in [0, 1]", "Lambertian albedo (1 with a texture)"},
      {"object", "specular", "", "0", "number or [r, g, b] in [0, 1] (needs exponent)", "Phong lobe k_s"},
      {"object", "exponent", "", "0", "integer in [0, 10000]", "Phong exponent n"},
      {"object", "constant", "radiance", "none", "number or [r, g, b] >= 0", "an unlit material (no diffuse, specular or exponent)"},
      {"object", "camera_visible", "", "true", "true | false", "false: hidden from the camera, still casts shadows"},
      {"transform", "up", "", "z", "z | y", "the axis that points up in the file (applied first)"},
      {"transform", "scale", "", "1", "number or [sx, sy, sz], none 0", "scale (after up)"},
      {"transform", "rotate_deg", "deg", "[0, 0, 0]", "[ax, ay, az]", "rotation about X, Y, Z (after scale)"},
      {"transform", "translate", "units", "[0, 0, 0]", "[x, y, z]", "translation (last)"},
      {"light point", "type", "", "(required)", "point", "a point light"},
      {"light point", "position", "units", "(required)", "[x, y, z]", "where it is"},
      {"light point", "intensity", "radiant intensity", "(required)", "number or [r, g, b] >= 0", "power per solid angle"},
      {"light linear", "type", "", "(required)", "linear", "a linear (tube) light"},
      {"light linear", "a", "units", "(required)", "[x, y, z]", "one end"},
      {"light linear", "b", "units", "(required)", "[x, y, z], != a", "the other end"},
      {"light linear", "intensity", "per unit length", "(required)", "number or [r, g, b] >= 0", "intensity per unit length"},
      {"light area", "type", "", "(required)", "area", "a planar polygon light"},
      {"light area", "vertices", "units", "(required)", "[[x, y, z], ...], planar, convex", "the polygon"},
      {"light area", "radiance", "radiance", "(required)", "number or [r, g, b] >= 0", "emitted radiance"},
  };
  // clang-format on
  return kKeys;
}

namespace {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

struct Ctx {
  std::string name;
  std::string baseDir;

  SourceLoc Loc(const toml::node& n) const {
    return SourceLoc{name, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
  }
  SourceLoc Loc(const toml::key& k) const {
    return SourceLoc{name, static_cast<int>(k.source().begin.line), static_cast<int>(k.source().begin.column)};
  }
  Status Err(const toml::node& n, const std::string& msg, ErrorCode c = ErrorCode::kInvalidArgument) const {
    return Status{c, msg, Loc(n)};
  }
};

// Every key of `t` must be one of SceneKeys()'s for `table` (the schema is the reader's list).
Status CheckKeys(const Ctx& cx, const toml::table& t, const std::string& table, const std::string& where) {
  std::set<std::string> allowed;
  for (const SceneKey& k : SceneKeys())
    if (k.table == table) allowed.insert(k.key);
  for (auto&& [k, v] : t) {
    if (!allowed.count(std::string(k.str()))) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      return Status{ErrorCode::kInvalidArgument, "unknown key '" + std::string(k.str()) + "' in " + where + " (known: " + list + ")", cx.Loc(k)};
    }
  }
  return {};
}

Status GetNumber(const Ctx& cx, const toml::node& n, const std::string& key, double& out) {
  const auto v = n.value<double>();
  if (!v || !(n.is_integer() || n.is_floating_point())) return cx.Err(n, key + " must be a number");
  if (!std::isfinite(*v)) return cx.Err(n, key + " must be finite", ErrorCode::kNonFinite);
  out = *v;
  return {};
}

Status GetInt(const Ctx& cx, const toml::node& n, const std::string& key, int& out) {
  double d;
  GBUF_RETURN_IF_ERROR(GetNumber(cx, n, key, d));
  if (d != std::floor(d) || std::fabs(d) > 2e9) return cx.Err(n, key + " must be an integer");
  out = static_cast<int>(d);
  return {};
}

Status GetVec3(const Ctx& cx, const toml::node& n, const std::string& key, Vec3& out) {
  const toml::array* a = n.as_array();
  if (!a || a->size() != 3) return cx.Err(n, key + " must be an array of 3 numbers");
  for (int k = 0; k < 3; ++k) GBUF_RETURN_IF_ERROR(GetNumber(cx, *a->get(static_cast<size_t>(k)), key, out[k]));
  return {};
}

Status GetRgb(const Ctx& cx, const toml::node& n, const std::string& key, Rgb& out) {
  if (n.is_integer() || n.is_floating_point()) {
    double v;
    GBUF_RETURN_IF_ERROR(GetNumber(cx, n, key, v));
    out = Rgb(v, v, v);
    return {};
  }
  Vec3 v;
  if (!GetVec3(cx, n, key, v).ok()) return cx.Err(n, key + " must be a number or [r, g, b]");
  out = v.array();
  return {};
}

Status GetBool(const Ctx& cx, const toml::node& n, const std::string& key, bool& out) {
  const auto v = n.value<bool>();
  if (!v || !n.is_boolean()) return cx.Err(n, key + " must be true or false");
  out = *v;
  return {};
}

Status GetString(const Ctx& cx, const toml::node& n, const std::string& key, std::string& out) {
  const auto v = n.value<std::string>();
  if (!v || !n.is_string()) return cx.Err(n, key + " must be a string");
  out = *v;
  return {};
}

Status ParseRender(const Ctx& cx, const toml::table& t, RenderSettings& r) {
  GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "render", "[render]"));
  if (auto n = t.get("mode")) {
    std::string m;
    GBUF_RETURN_IF_ERROR(GetString(cx, *n, "mode", m));
    if (auto s = ParseShadeMode(m, r); !s.ok()) return cx.Err(*n, s.message());
  }
  if (auto n = t.get("aa")) {
    std::string a;
    if (n->is_string()) {
      GBUF_RETURN_IF_ERROR(GetString(cx, *n, "aa", a));
    } else {
      int k = 0;
      GBUF_RETURN_IF_ERROR(GetInt(cx, *n, "aa", k));
      a = std::to_string(k);
    }
    if (auto s = ParseAntiAlias(a, r); !s.ok()) return cx.Err(*n, s.message());
  }
  if (auto n = t.get("filter")) {
    std::string f;
    GBUF_RETURN_IF_ERROR(GetString(cx, *n, "filter", f));
    if (auto s = ParseFilter(f, r); !s.ok()) return cx.Err(*n, s.message());
  }
  if (auto n = t.get("shadow_resolution")) {
    GBUF_RETURN_IF_ERROR(GetInt(cx, *n, "shadow_resolution", r.shadowResolution));
    if (r.shadowResolution < 0 || r.shadowResolution > 8192) return cx.Err(*n, "shadow_resolution must be 0 (automatic) or 1..8192");
  }
  if (r.filter == PixelFilter::kTent && r.antiAlias != AntiAlias::kExact)
    return cx.Err(*t.get("filter"), "the tent filter needs aa = \"exact\"");
  if (auto n = t.get("exposure")) GBUF_RETURN_IF_ERROR(GetNumber(cx, *n, "exposure", r.exposureStops));
  if (auto n = t.get("background")) GBUF_RETURN_IF_ERROR(GetRgb(cx, *n, "background", r.background));
  if (auto n = t.get("buffer")) GBUF_RETURN_IF_ERROR(GetBool(cx, *n, "buffer", r.useBuffer));
  return {};
}

Status ParseCamera(const Ctx& cx, const toml::table& t, Camera& c) {
  GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "camera", "[camera]"));
  std::string type = "perspective";
  if (auto n = t.get("type")) {
    GBUF_RETURN_IF_ERROR(GetString(cx, *n, "type", type));
    if (type != "ortho" && type != "perspective") return cx.Err(*n, "camera type must be \"ortho\" or \"perspective\", got \"" + type + "\"");
  }
  c.type = type == "ortho" ? CameraType::kOrtho : CameraType::kPerspective;
  for (const char* key : {"eye", "target", "resolution"})
    if (!t.get(key)) return Status{ErrorCode::kInvalidArgument, std::string("[camera] needs '") + key + "'", cx.Loc(t)};
  GBUF_RETURN_IF_ERROR(GetVec3(cx, *t.get("eye"), "eye", c.eye));
  GBUF_RETURN_IF_ERROR(GetVec3(cx, *t.get("target"), "target", c.target));
  c.up = Vec3(0, 0, 1);
  if (auto n = t.get("up")) GBUF_RETURN_IF_ERROR(GetVec3(cx, *n, "up", c.up));
  const toml::node& res = *t.get("resolution");
  const toml::array* ra = res.as_array();
  if (!ra || ra->size() != 2) return cx.Err(res, "resolution must be [width, height] in pixels");
  GBUF_RETURN_IF_ERROR(GetInt(cx, *ra->get(0), "resolution", c.width));
  GBUF_RETURN_IF_ERROR(GetInt(cx, *ra->get(1), "resolution", c.height));
  if (c.width < 1 || c.height < 1 || c.width > 16384 || c.height > 16384)
    return cx.Err(res, "resolution must be 1..16384 pixels each way");
  if (c.type == CameraType::kOrtho) {
    const toml::node* n = t.get("width");
    if (!n) return Status{ErrorCode::kInvalidArgument, "an ortho camera needs 'width' (the view's width in scene units)", cx.Loc(t)};
    if (t.get("fov_deg")) return cx.Err(*t.get("fov_deg"), "fov_deg is for perspective cameras (ortho takes width)");
    GBUF_RETURN_IF_ERROR(GetNumber(cx, *n, "width", c.widthUnits));
    if (!(c.widthUnits > 0)) return cx.Err(*n, "width must be > 0");
  } else {
    const toml::node* n = t.get("fov_deg");
    if (!n) return Status{ErrorCode::kInvalidArgument, "a perspective camera needs 'fov_deg' (the angle across the image width)", cx.Loc(t)};
    if (t.get("width")) return cx.Err(*t.get("width"), "width is for ortho cameras (perspective takes fov_deg)");
    GBUF_RETURN_IF_ERROR(GetNumber(cx, *n, "fov_deg", c.fovDeg));
    if (!(c.fovDeg > 0 && c.fovDeg < 180)) return cx.Err(*n, "fov_deg must be in (0, 180)");
  }
  const Vec3 fwd = c.target - c.eye;
  if (!(fwd.norm() > 0)) return cx.Err(*t.get("target"), "target equals eye");
  if (!(fwd.normalized().cross(c.up).norm() > 1e-9))
    return cx.Err(t.get("up") ? *t.get("up") : *t.get("target"), "up is parallel to the view direction");
  return {};
}

Status ParseTransform(const Ctx& cx, const toml::node& n, gbuf::Affine3& out) {
  if (const toml::array* rows = n.as_array()) {
    if (rows->size() != 3 && rows->size() != 4) return cx.Err(n, "a transform matrix has 3 or 4 rows of 4 numbers");
    for (size_t i = 0; i < rows->size(); ++i) {
      const toml::array* row = rows->get(i)->as_array();
      if (!row || row->size() != 4) return cx.Err(*rows->get(i), "a transform matrix row has 4 numbers");
      double v[4];
      for (size_t k = 0; k < 4; ++k) GBUF_RETURN_IF_ERROR(GetNumber(cx, *row->get(k), "transform", v[k]));
      if (i == 3) {
        if (v[0] != 0 || v[1] != 0 || v[2] != 0 || v[3] != 1)
          return cx.Err(*rows->get(i), "the 4th row of a transform must be [0, 0, 0, 1] (affine only)");
        continue;
      }
      for (int k = 0; k < 3; ++k) out.A(static_cast<int>(i), k) = v[k];
      out.b[static_cast<int>(i)] = v[3];
    }
    return {};
  }
  const toml::table* t = n.as_table();
  if (!t) return cx.Err(n, "transform must be a table { up, scale, rotate_deg, translate } or a matrix");
  GBUF_RETURN_IF_ERROR(CheckKeys(cx, *t, "transform", "transform"));
  gbuf::Affine3 m;
  if (auto u = t->get("up")) {
    std::string up;
    GBUF_RETURN_IF_ERROR(GetString(cx, *u, "up", up));
    if (up == "y") {
      m = gbuf::Affine3::RotateDeg(90, 0, 0);  // +Y up in the file becomes +Z
    } else if (up != "z") {
      return cx.Err(*u, "up must be \"z\" or \"y\"");
    }
  }
  if (auto s = t->get("scale")) {
    Vec3 sc;
    if (s->is_integer() || s->is_floating_point()) {
      double v;
      GBUF_RETURN_IF_ERROR(GetNumber(cx, *s, "scale", v));
      sc = Vec3(v, v, v);
    } else {
      GBUF_RETURN_IF_ERROR(GetVec3(cx, *s, "scale", sc));
    }
    if (!(sc.array() != 0).all()) return cx.Err(*s, "scale must not be 0");
    m = gbuf::Affine3::Scale(sc.x(), sc.y(), sc.z()) * m;
  }
  if (auto r = t->get("rotate_deg")) {
    Vec3 a;
    GBUF_RETURN_IF_ERROR(GetVec3(cx, *r, "rotate_deg", a));
    m = gbuf::Affine3::RotateDeg(a.x(), a.y(), a.z()) * m;
  }
  if (auto tr = t->get("translate")) {
    Vec3 a;
    GBUF_RETURN_IF_ERROR(GetVec3(cx, *tr, "translate", a));
    m = gbuf::Affine3::Translate(a.x(), a.y(), a.z()) * m;
  }
  out = m;
  return {};
}

gbuf::Expected<gbuf::Mesh> LoadMeshFile(const Ctx& cx, const toml::node& n, const std::string& file, double fn) {
  std::filesystem::path p(file);
  if (p.is_relative() && !cx.baseDir.empty()) p = std::filesystem::path(cx.baseDir) / p;
  const std::string path = p.string();
  std::string ext = p.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext == ".csg" || ext == ".toml") {  // a CSG part (OpenSCAD export or gbcam's TOML), meshed by CGAL
    auto tree = gbuf::ReadCsg(path);
    if (!tree) return tree.status();
    gbuf::CsgMeshOptions mo;
    mo.fn = fn;
    auto mesh = gbuf::CsgToMesh(*tree, mo);
    if (!mesh) return mesh.status();
    return std::move(mesh.value());
  }
  if (ext == ".nrrd" || ext == ".nhdr")
    return cx.Err(n, "volume parts are not read into scenes: mesh the iso-surface first", ErrorCode::kUnsupported);
  auto mf = gbuf::ReadMesh(path);
  if (!mf) return mf.status();
  return std::move(mf->mesh);
}

Status ParseObject(const Ctx& cx, const toml::table& t, size_t index, Object& o) {
  GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "object", "[[object]]"));
  double fn = 64;  // CSG parts: fragments per circle of their mesh
  if (auto n = t.get("fn")) {
    GBUF_RETURN_IF_ERROR(GetNumber(cx, *n, "fn", fn));
    if (!(fn >= 3 && fn <= 1000)) return cx.Err(*n, "fn must be 3..1000 fragments per circle");
  }
  o.name = "object " + std::to_string(index + 1);
  if (auto n = t.get("name")) GBUF_RETURN_IF_ERROR(GetString(cx, *n, "name", o.name));
  const toml::node* meshNode = t.get("mesh");
  const toml::node* vn = t.get("vertices");
  const toml::node* tn = t.get("triangles");
  if (meshNode && (vn || tn)) return cx.Err(*meshNode, "an object has either 'mesh' or 'vertices' + 'triangles', not both");
  if (meshNode) {
    std::string file;
    GBUF_RETURN_IF_ERROR(GetString(cx, *meshNode, "mesh", file));
    if (!t.get("name")) o.name = file;
    auto m = LoadMeshFile(cx, *meshNode, file, fn);
    if (!m) {
      const Status& s = m.status();
      // Keep the mesh reader's own location (file:line); add where the scene named it.
      return Status{s.code(), (s.loc().empty() ? "" : s.loc().ToString() + ": ") + s.message(), cx.Loc(*meshNode)};
    }
    o.mesh = std::move(m.value());
  } else {
    if (!vn || !tn) return Status{ErrorCode::kInvalidArgument, "an object needs 'mesh' or both 'vertices' and 'triangles'", cx.Loc(t)};
    const toml::array* va = vn->as_array();
    const toml::array* ta = tn->as_array();
    if (!va) return cx.Err(*vn, "vertices must be an array of [x, y, z]");
    if (!ta) return cx.Err(*tn, "triangles must be an array of [i, j, k]");
    for (const toml::node& e : *va) {
      Vec3 v;
      GBUF_RETURN_IF_ERROR(GetVec3(cx, e, "vertex", v));
      o.mesh.vertices.push_back(v);
    }
    for (const toml::node& e : *ta) {
      const toml::array* tri = e.as_array();
      if (!tri || tri->size() != 3) return cx.Err(e, "a triangle is [i, j, k] (0-based vertex indices)");
      std::array<int32_t, 3> ids{};
      for (size_t k = 0; k < 3; ++k) {
        int id;
        GBUF_RETURN_IF_ERROR(GetInt(cx, *tri->get(k), "triangle index", id));
        if (id < 0 || id >= static_cast<int>(o.mesh.vertices.size()))
          return cx.Err(*tri->get(k), "vertex index " + std::to_string(id) + " out of range (0.." +
                                          std::to_string(o.mesh.vertices.size()) + ")", ErrorCode::kBadIndex);
        ids[k] = id;
      }
      o.mesh.triangles.push_back(ids);
    }
    if (o.mesh.triangles.empty()) return cx.Err(*tn, "an object needs at least one triangle", ErrorCode::kNoTriangles);
  }
  if (auto n = t.get("uv")) {
    if (meshNode) return cx.Err(*n, "uv is given per vertex of an inline mesh ('vertices'), not for a mesh file");
    const toml::array* ua = n->as_array();
    if (!ua) return cx.Err(*n, "uv must be an array of [u, v], one per vertex");
    for (const toml::node& e : *ua) {
      const toml::array* pa = e.as_array();
      if (!pa || pa->size() != 2) return cx.Err(e, "a texture coordinate is [u, v]");
      Eigen::Vector2d w;
      GBUF_RETURN_IF_ERROR(GetNumber(cx, *pa->get(0), "u", w.x()));
      GBUF_RETURN_IF_ERROR(GetNumber(cx, *pa->get(1), "v", w.y()));
      o.uv.push_back(w);
    }
    if (o.uv.size() != o.mesh.vertices.size())
      return cx.Err(*n, "uv has " + std::to_string(o.uv.size()) + " entries for " + std::to_string(o.mesh.vertices.size()) +
                            " vertices");
  }
  if (auto n = t.get("texture")) {
    std::string file;
    GBUF_RETURN_IF_ERROR(GetString(cx, *n, "texture", file));
    if (!t.get("uv")) return cx.Err(*n, "a texture needs uv (one [u, v] per vertex)");
    std::filesystem::path p(file);
    if (p.is_relative() && !cx.baseDir.empty()) p = std::filesystem::path(cx.baseDir) / p;
    auto tex = ReadTexture(p.string());
    if (!tex) {
      const Status& s = tex.status();
      return Status{s.code(), (s.loc().empty() ? "" : s.loc().ToString() + ": ") + s.message(), cx.Loc(*n)};
    }
    o.material.texture = std::move(tex.value());
    // Unless given, the albedo a texture multiplies is 1 (the texture is the albedo).
    if (!t.get("diffuse")) o.material.diffuse = Rgb(1, 1, 1);
  }
  if (auto n = t.get("transform")) {
    gbuf::Affine3 m;
    GBUF_RETURN_IF_ERROR(ParseTransform(cx, *n, m));
    if (!(std::fabs(m.A.determinant()) > 0)) return cx.Err(*n, "the transform is singular");
    for (Vec3& v : o.mesh.vertices) v = m(v);
    if (m.A.determinant() < 0)  // a mirror turns the winding inside out: restore outward normals
      for (auto& tri : o.mesh.triangles) std::swap(tri[1], tri[2]);
  }
  Material& mat = o.material;
  if (auto n = t.get("constant")) {
    if (t.get("diffuse") || t.get("specular") || t.get("exponent"))
      return cx.Err(*n, "a constant (unlit) material takes no diffuse, specular or exponent");
    mat.kind = MaterialKind::kConstant;
    GBUF_RETURN_IF_ERROR(GetRgb(cx, *n, "constant", mat.constant));
    if ((mat.constant < 0).any()) return cx.Err(*n, "constant must be >= 0");
  } else {
    if (auto n = t.get("diffuse")) {
      GBUF_RETURN_IF_ERROR(GetRgb(cx, *n, "diffuse", mat.diffuse));
      if ((mat.diffuse < 0).any() || (mat.diffuse > 1).any()) return cx.Err(*n, "diffuse albedo must be in [0, 1]");
    }
    if (auto n = t.get("specular")) {
      GBUF_RETURN_IF_ERROR(GetRgb(cx, *n, "specular", mat.specular));
      if ((mat.specular < 0).any() || (mat.specular > 1).any()) return cx.Err(*n, "specular must be in [0, 1]");
      if (!t.get("exponent")) return cx.Err(*n, "a specular lobe needs 'exponent' (an integer)");
    }
    if (auto n = t.get("exponent")) {
      GBUF_RETURN_IF_ERROR(GetInt(cx, *n, "exponent", mat.exponent));
      if (mat.exponent < 0 || mat.exponent > kMaxPhongExponent)
        return cx.Err(*n, "exponent must be an integer in [0, " + std::to_string(kMaxPhongExponent) + "]");
    }
  }
  if (auto n = t.get("camera_visible")) GBUF_RETURN_IF_ERROR(GetBool(cx, *n, "camera_visible", o.cameraVisible));
  return {};
}

Status ParseLight(const Ctx& cx, const toml::table& t, Light& l) {
  const toml::node* tn = t.get("type");
  if (!tn) return Status{ErrorCode::kInvalidArgument, "a light needs 'type' (\"point\", \"linear\" or \"area\")", cx.Loc(t)};
  std::string type;
  GBUF_RETURN_IF_ERROR(GetString(cx, *tn, "type", type));
  auto need = [&](const char* key) -> Status {
    if (!t.get(key)) return Status{ErrorCode::kInvalidArgument, "a " + type + " light needs '" + key + "'", cx.Loc(t)};
    return {};
  };
  if (type == "point") {
    GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "light point", "a point light"));
    l.type = LightType::kPoint;
    GBUF_RETURN_IF_ERROR(need("position"));
    GBUF_RETURN_IF_ERROR(need("intensity"));
    GBUF_RETURN_IF_ERROR(GetVec3(cx, *t.get("position"), "position", l.position));
    GBUF_RETURN_IF_ERROR(GetRgb(cx, *t.get("intensity"), "intensity", l.intensity));
    if ((l.intensity < 0).any()) return cx.Err(*t.get("intensity"), "intensity must be >= 0");
  } else if (type == "linear") {
    GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "light linear", "a linear light"));
    l.type = LightType::kLinear;
    for (const char* k : {"a", "b", "intensity"}) GBUF_RETURN_IF_ERROR(need(k));
    GBUF_RETURN_IF_ERROR(GetVec3(cx, *t.get("a"), "a", l.a));
    GBUF_RETURN_IF_ERROR(GetVec3(cx, *t.get("b"), "b", l.b));
    GBUF_RETURN_IF_ERROR(GetRgb(cx, *t.get("intensity"), "intensity", l.intensity));
    if ((l.intensity < 0).any()) return cx.Err(*t.get("intensity"), "intensity must be >= 0");
    if (!((l.b - l.a).norm() > 0)) return cx.Err(*t.get("b"), "a linear light needs a != b");
  } else if (type == "area") {
    GBUF_RETURN_IF_ERROR(CheckKeys(cx, t, "light area", "an area light"));
    l.type = LightType::kArea;
    GBUF_RETURN_IF_ERROR(need("vertices"));
    GBUF_RETURN_IF_ERROR(need("radiance"));
    const toml::array* va = t.get("vertices")->as_array();
    if (!va) return cx.Err(*t.get("vertices"), "vertices must be an array of [x, y, z]");
    for (const toml::node& e : *va) {
      Vec3 v;
      GBUF_RETURN_IF_ERROR(GetVec3(cx, e, "vertex", v));
      l.vertices.push_back(v);
    }
    GBUF_RETURN_IF_ERROR(GetRgb(cx, *t.get("radiance"), "radiance", l.radiance));
    if ((l.radiance < 0).any()) return cx.Err(*t.get("radiance"), "radiance must be >= 0");
    if (auto f = MakeAreaLightFrame(l); !f) return cx.Err(*t.get("vertices"), f.status().message());
  } else {
    return cx.Err(*tn, "light type must be \"point\", \"linear\" or \"area\", got \"" + type + "\"");
  }
  return {};
}

}  // namespace

Status ParseAntiAlias(const std::string& text, RenderSettings& settings) {
  if (text == "exact") {
    settings.antiAlias = AntiAlias::kExact;
    return {};
  }
  auto number = [](const std::string& num, long& v) {
    char* end = nullptr;
    v = std::strtol(num.c_str(), &end, 10);
    return !num.empty() && end && *end == '\0';
  };
  long v = 0;
  if (text.rfind("ss:", 0) == 0 && number(text.substr(3), v) && v >= 1 && v <= 256) {
    const long k = std::lround(std::sqrt(static_cast<double>(v)));
    if (k * k == v) {
      settings.antiAlias = AntiAlias::kSupersample;
      settings.aa = static_cast<int>(k);
      return {};
    }
  } else if (number(text, v) && v >= 1 && v <= 16) {
    settings.antiAlias = AntiAlias::kSupersample;
    settings.aa = static_cast<int>(v);
    return {};
  }
  return {ErrorCode::kInvalidArgument,
          "aa must be \"exact\", \"ss:N\" with N a square 1, 4, 9, ..., 256 (sub-samples per pixel) or K in 1..16 "
          "(K x K sub-samples), got \"" + text + "\""};
}

Status ParseFilter(const std::string& text, RenderSettings& settings) {
  if (text == "box") {
    settings.filter = PixelFilter::kBox;
    return {};
  }
  if (text == "tent") {
    settings.filter = PixelFilter::kTent;
    return {};
  }
  return {ErrorCode::kInvalidArgument, "filter must be \"box\" or \"tent\", got \"" + text + "\""};
}

Status ParseShadeMode(const std::string& text, RenderSettings& settings) {
  if (text == "exact") {
    settings.mode = ShadeMode::kExact;
    return {};
  }
  if (text.rfind("mc:", 0) == 0) {
    const std::string num = text.substr(3);
    char* end = nullptr;
    const long v = std::strtol(num.c_str(), &end, 10);
    if (!num.empty() && end && *end == '\0' && v >= 1 && v <= (1 << 20)) {
      settings.mode = ShadeMode::kMonteCarlo;
      settings.samples = static_cast<int>(v);
      return {};
    }
  }
  return {ErrorCode::kInvalidArgument, "mode must be \"exact\" or \"mc:N\" with N in 1..1048576, got \"" + text + "\""};
}

gbuf::Expected<Scene> ParseScene(std::string_view text, const std::string& name, const std::string& baseDir) {
  Ctx cx{name, baseDir};
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(name));
  } catch (const toml::parse_error& e) {
    return Status(ErrorCode::kSyntax, std::string(e.description()),
                  SourceLoc{name, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)});
  }
  GBUF_RETURN_IF_ERROR(CheckKeys(cx, root, "scene", "the scene"));
  Scene s;
  if (auto n = root.get("render")) {
    const toml::table* t = n->as_table();
    if (!t) return cx.Err(*n, "[render] must be a table");
    GBUF_RETURN_IF_ERROR(ParseRender(cx, *t, s.settings));
  }
  const toml::node* cn = root.get("camera");
  if (!cn || !cn->as_table()) return Status{ErrorCode::kInvalidArgument, "the scene needs a [camera] table", SourceLoc{name, 1, 0}};
  GBUF_RETURN_IF_ERROR(ParseCamera(cx, *cn->as_table(), s.camera));
  if (auto n = root.get("object")) {
    const toml::array* a = n->as_array();
    if (!a) return cx.Err(*n, "objects are written [[object]]");
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::table* t = a->get(i)->as_table();
      if (!t) return cx.Err(*a->get(i), "objects are written [[object]]");
      Object o;
      GBUF_RETURN_IF_ERROR(ParseObject(cx, *t, i, o));
      s.objects.push_back(std::move(o));
    }
  }
  if (auto n = root.get("light")) {
    const toml::array* a = n->as_array();
    if (!a) return cx.Err(*n, "lights are written [[light]]");
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::table* t = a->get(i)->as_table();
      if (!t) return cx.Err(*a->get(i), "lights are written [[light]]");
      Light l;
      GBUF_RETURN_IF_ERROR(ParseLight(cx, *t, l));
      s.lights.push_back(std::move(l));
    }
  }
  if (s.objects.empty()) return Status{ErrorCode::kInvalidArgument, "the scene has no [[object]]", SourceLoc{name, 1, 0}};
  if (s.lights.empty()) return Status{ErrorCode::kInvalidArgument, "the scene has no [[light]]", SourceLoc{name, 1, 0}};
  // Values that depend on several keys (planar light polygons, ...) are checked as a whole.
  if (Status v = ValidateScene(s); !v.ok()) return Status{v.code(), v.message(), SourceLoc{name, 0, 0}};
  return s;
}

gbuf::Expected<Scene> ReadScene(const std::string& path) {
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return bytes.status();
  return ParseScene(*bytes, path, std::filesystem::path(path).parent_path().string());
}

}  // namespace render
