// Small builders of CSG trees for the tests (csg_test, csg_mesh_test).
#pragma once

#include <utility>
#include <vector>

#include "gbuf/csg.h"

namespace gbuf::testing_csg {

inline CsgNode Box(double x, double y, double z, bool center = false) {
  CsgNode n;
  n.kind = CsgNode::Kind::kBox;
  n.size = Eigen::Vector3d(x, y, z);
  n.center = center;
  return n;
}

inline CsgNode Op(CsgNode::Kind kind, std::vector<CsgNode> children) {
  CsgNode n;
  n.kind = kind;
  n.children = std::move(children);
  return n;
}

// The node moved by T (applied after its own transform).
inline CsgNode Moved(CsgNode n, const Affine3& T) {
  n.transform = T * n.transform;
  return n;
}

inline CsgTree Tree(CsgNode root) {
  CsgTree t;
  t.root = std::move(root);
  return t;
}

}  // namespace gbuf::testing_csg
