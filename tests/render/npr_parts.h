// The sample parts of the NPR tests and benchmark: the gearwheel (npm stl-models), the bracket
// (samples/csg/bracket.scad meshed by OpenSCAD) and the flange (samples/csg/flange.scad as
// OpenSCAD's CSG tree, rendered exactly, with OpenSCAD's own mesh for the ground truth).
#pragma once

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "gbuf/csg_io.h"
#include "gbuf/mesh_io.h"
#include "npr_oracle.h"
#include "render/view.h"

namespace nprtest {

struct SamplePart {
  std::string name;
  gbuf::Mesh mesh;                        // what the ground truth is computed on
  std::shared_ptr<gbuf::CsgTree> csg;     // set: the picture renders this tree, not the mesh
  gbuf::Bbox3 bounds;
  render::ViewObject Object() const {
    render::ViewObject o;
    if (csg) o.csg = csg.get();
    else o.mesh = &mesh;
    return o;
  }
};

// OpenSCAD exports of samples/csg/NAME.scad into `dir` (STL binary, and .csg).
inline bool OpenScadExport(const std::string& openscad, const std::string& source, const std::string& name,
                           const std::string& dir, bool csg) {
  if (openscad.empty()) return false;
  std::filesystem::create_directories(dir);
  const std::string scad = source + "/samples/csg/" + name + ".scad";
  const std::string stl = dir + "/" + name + ".stl", tree = dir + "/" + name + ".csg";
  if (!std::filesystem::exists(stl) &&
      std::system((openscad + " --export-format binstl -o " + stl + " " + scad + " 2>/dev/null").c_str()) != 0)
    return false;
  if (csg && !std::filesystem::exists(tree) && std::system((openscad + " -o " + tree + " " + scad + " 2>/dev/null").c_str()) != 0)
    return false;
  return true;
}

// Loads a sample part; false (and a reason) when its peer is missing.
inline bool LoadSample(const std::string& name, const std::string& stlModels, const std::string& openscad,
                       const std::string& source, const std::string& tmp, SamplePart& out, std::string& why) {
  out.name = name;
  if (name == "gearwheel") {
    auto f = gbuf::ReadMesh(stlModels + "/objects/gearwheel.bin.stl");
    if (!f) {
      why = f.status().ToString();
      return false;
    }
    out.mesh = std::move(f->mesh);
    out.bounds = out.mesh.Bounds();
    return true;
  }
  const bool csg = name == "flange";
  if (!OpenScadExport(openscad, source, name, tmp, csg)) {
    why = "openscad export of " + name + ".scad failed (openscad: '" + openscad + "')";
    return false;
  }
  auto f = gbuf::ReadMesh(tmp + "/" + name + ".stl");
  if (!f) {
    why = f.status().ToString();
    return false;
  }
  out.mesh = std::move(f->mesh);
  out.bounds = out.mesh.Bounds();
  if (csg) {
    auto t = gbuf::ReadCsg(tmp + "/" + name + ".csg");
    if (!t) {
      why = t.status().ToString();
      return false;
    }
    out.csg = std::make_shared<gbuf::CsgTree>(std::move(t).value());
  }
  return true;
}

// The oracle's camera from a framed view's numbers.
inline oracle::Camera OracleCamera(const render::View& v) {
  oracle::Camera c;
  c.R = v.rays.R;
  c.origin = v.rays.origin;
  c.perspective = v.rays.perspective;
  c.nearMm = v.rays.nearMm;
  c.x0 = v.grid.x0;
  c.y0 = v.grid.y0;
  c.h = v.grid.h;
  c.nx = v.grid.nx;
  c.ny = v.grid.ny;
  return c;
}

}  // namespace nprtest
