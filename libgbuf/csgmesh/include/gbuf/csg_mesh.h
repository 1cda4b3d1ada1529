// CSG trees to closed triangle meshes with CGAL's Polygon Mesh Processing corefinement: the
// `gbuf::csgmesh` target, the only unit that includes CGAL (its compile cost and -frounding-math
// stay there). Link it only where a mesh of a CSG part is needed.
#pragma once

#include <cstdint>

#include "gbuf/base/status.h"
#include "gbuf/csg.h"
#include "gbuf/mesh.h"

namespace gbuf {

struct CsgMeshOptions {
  // Circles tessellated as OpenSCAD does: fragments = fn > 0 ? max(fn, 3)
  // : ceil(max(min(360 / fa, 2πr / fs), 5)), with each node's own $fn/$fa/$fs unless overridden
  // here (> 0).
  double fn = 0;
};
struct CsgMeshStats {
  int64_t booleans = 0;
  double seconds = 0;
};
// A closed triangle mesh of the tree (vertices inscribed in the curved surfaces, as OpenSCAD's),
// evaluated with exact-predicate, exact-construction corefinement.
Expected<Mesh> CsgToMesh(const CsgTree& tree, const CsgMeshOptions& opt = {},
                         CsgMeshStats* stats = nullptr);

}  // namespace gbuf
