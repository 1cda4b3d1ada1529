// Parts as the runner sees them: a mesh, a CSG tree (rendered straight from its exact primitives)
// or a volume (the iso-surface of a scalar grid), read and placed from a file, rendered into
// G-buffers along the tool axis, and meshed for the exact CL (a CSG tree through CGAL).
#pragma once

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "gbuf/csg.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"
#include "gbuf/rasterize.h"
#include "gbuf/volume.h"

namespace jobs {

// What a part is made of: a mesh, a CSG tree (rendered directly, exact primitives) or a volume
// (iso-surface of a scalar grid). Only meshes have triangles (mesh is empty otherwise).
enum class PartKind { kMesh, kCsg, kVolume };

struct Part {
  std::string source;  // file path or "built-in demo relief"
  std::string format;
  PartKind kind = PartKind::kMesh;
  std::shared_ptr<const gbuf::CsgTree> csg;      // kCsg
  std::shared_ptr<const gbuf::Volume> volume;    // kVolume
  gbuf::Mesh mesh;          // what is machined (holes capped unless kept)
  gbuf::MeshStats stats;    // of `mesh`
  gbuf::MeshStats asRead;   // of the file as read
  int holesCapped = 0;
  std::vector<std::string> warnings;
};

// The mesh the exact CL runs on: a mesh part's own, or a CSG part meshed by CGAL at fn fragments
// per circle (circles with an explicit polygonal $fn kept as they are), and δ, how far it may
// stray from the part (gbuf::CsgTessellationBound; 0 for a mesh part). A volume has none.
struct ExactMesh {
  gbuf::Mesh owned;
  const gbuf::Mesh* mesh = nullptr;
  double delta = 0;
};
gbuf::Status MakeExactMesh(const Part& part, double fn, ExactMesh& out);

// Reads and places a part by its extension: .csg (OpenSCAD) or .toml (CSG), .nrrd/.nhdr
// (volume, solid where the samples are ≥ iso; NaN iso: halfway between the smallest and largest
// sample), anything else a mesh. An open mesh's holes are capped (gbuf::CapHoles) unless
// capHoles is false, with a warning either way. For CSG and volume parts stats.bounds holds the
// solid's bounds and the triangle counts are 0.
gbuf::Expected<Part> LoadPart(const std::string& path, const gbuf::Placement& placement,
                              bool capHoles = true, double iso = std::nan(""));

// A mesh part from vertices and triangles in memory (counter-clockwise seen from outside), placed
// and capped as LoadPart does a mesh file's; `source` names it in messages. kNoTriangles for no
// triangles, kNonFinite for a non-finite vertex, kInvalidArgument for an index out of range.
gbuf::Expected<Part> MakeMeshPart(gbuf::Mesh mesh, const gbuf::Placement& placement, bool capHoles,
                                  std::string source);
// A CSG part from a tree already read (gbuf::ParseCsgToml, gbuf::ParseOpenScadCsg), placed as
// LoadPart places a file's; `source` names it in messages, `format` is reported. kNoTriangles
// when the tree holds no solid.
gbuf::Expected<Part> MakeCsgPart(gbuf::CsgTree tree, const gbuf::Placement& placement, std::string source,
                                 std::string format);
// A volume part from a lattice (values x fastest; solid where ≥ iso; NaN iso: halfway between the
// smallest and largest sample, with a warning), placed as LoadPart places an NRRD file's (up must
// be Z). kInvalidArgument for a lattice without nx·ny·nz samples or a spacing ≤ 0, kNonFinite for
// a non-finite sample, origin or spacing; kNoTriangles when no sample reaches iso.
gbuf::Expected<Part> MakeVolumePart(gbuf::Volume vol, const gbuf::Placement& placement, double iso,
                                    const std::string& path);

// The part's G-buffer on `grid`: the mesh rasterizer, the direct CSG renderer or the volume ray
// marcher. `conservative` adds the conservative max plane (depthHi) where the part has one
// (meshes, volumes, CSG trees without polyhedra); false is returned where it has none.
bool RenderPartInto(const Part& part, const gbuf::Grid& grid, gbuf::GBuffer& out,
                    gbuf::RenderStats* stats, bool conservative);
gbuf::GBuffer RenderPart(const Part& part, const gbuf::Grid& grid, gbuf::RenderStats* stats = nullptr);
// Rows [row0, row0 + rows) of RenderPart(part, whole) (a strip; grid whole.Sub(0, row0, nx, rows)).
// A mesh's strip is the whole buffer's rows to the last bit (the whole grid's pixel centres); a
// CSG tree's or a volume's is rendered on the strip's own grid, whose pixel centres may differ from
// the whole grid's by an ulp of the coordinate.
gbuf::GBuffer RenderPartRows(const Part& part, const gbuf::Grid& whole, int row0, int rows);
bool HasConservativePlane(const Part& part);
Part MakePart(gbuf::Mesh mesh, std::string source);

const char* PartKindName(PartKind k);  // "mesh", "csg", "volume"

// The part's top z at any (x, y) (gbuf::kNoHit where nothing is): exact, per point — a mesh
// through a bin index of its triangles, a CSG tree by its ray intervals, a volume by marching
// its column. Built once; At is thread-safe.
class PartTopProbe {
 public:
  explicit PartTopProbe(const Part& part);
  ~PartTopProbe();
  double At(double x, double y) const;

 private:
  struct Index;
  const Part& part_;
  std::unique_ptr<Index> index_;
};

}  // namespace jobs
