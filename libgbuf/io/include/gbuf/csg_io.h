// CSG readers: OpenSCAD's flattened CSG export (`.csg`, what `openscad -o part.csg part.scad`
// writes) and a native TOML description for parts written by hand.
//
// OpenSCAD .csg: the nodes multmatrix, cube, sphere, cylinder, polyhedron, linear_extrude,
// rotate_extrude, polygon, circle, square, union, difference, intersection, group (a union),
// render and colo(u)r (transparent: their children), import (an STL/OFF/OBJ/PLY mesh leaf, path
// relative to the .csg file). Arguments as OpenSCAD writes them, named or in its parameter order
// (multmatrix's matrix is unnamed); $fn/$fa/$fs are kept on each node for the mesh path. An
// unsupported node (hull, minkowski, offset, projection, surface, text, linear_extrude with twist
// or scale ≠ 1, rotate_extrude with angle ≠ 360, …) is an error naming the node and its line; so
// is a syntax error (file:line:col).
//
// What the .csg reader does with the tree: multmatrix chains fold into CsgNode::transform
// (parent ∘ child); a node with several children under multmatrix/group/union/render/color is a
// kUnion carrying the frame, one child becomes that child with the frame composed in, nested
// unions are spliced and empty ones dropped (an empty first operand empties a difference, any
// empty operand an intersection). A .csg with no object gives an empty kUnion root. Polyhedron
// faces (clockwise seen from outside, OpenSCAD's rule) are reversed to counter-clockwise, convex
// ones fanned and the others ear-clipped. 2-D children of extrusions take the upper-left 2x2 and
// (tx, ty) of their multmatrix into Shape2::A, b; a matrix that mixes z with x, y is unsupported.
// Nodes under % (background) and * (disabled) are not part of the model and are skipped; # and !
// are ignored. Arguments the reader does not use (convexity, slices, timestamp, ...) are ignored.
// Every error carries file:line:col.
//
// TOML (`.toml`): one top-level [part] table (no other top-level key) with
//   csg = <node>     required: the part
//   eps = <number>   optional, ≥ 0: CsgTree::eps in mm (0 or absent: automatic)
// A 3-D <node> is a table (inline or not) with exactly one shape key:
//   box = [x, y, z] | s            [0, size] (center: around the origin); all > 0
//   sphere = r                     at the origin
//   cylinder = { h, r } | { h, r1, r2 }   z in [0, h] (center: [−h/2, h/2]); r1 at the bottom
//   torus = { R, r }               about Z, major radius R, minor r
//   linear_extrude = { h, shape = <shape2> }   z in [0, h] (center: [−h/2, h/2])
//   rotate_extrude = { shape = <shape2> }      the shape's (x, y) is (radius, z), full turn
//   mesh = "file.stl"              an STL/OBJ/OFF/PLY mesh leaf, relative to the TOML's folder
//   union = [<node>, ...] | difference = [<node>, ...] (the first minus the rest)
//   | intersection = [<node>, ...]
// and optionally
//   center = bool                  box, cylinder and linear_extrude only
//   scale = [sx, sy, sz] | s       non-zero
//   rotate = [ax, ay, az] | a      degrees, about X then Y then Z (OpenSCAD's rotate; a: about Z)
//   translate = [x, y, z]
//   fn, fa, fs                     OpenSCAD's $fn/$fa/$fs for the mesh path (fn ≥ 0, fa, fs > 0),
//                                  for this node and, as in OpenSCAD, every node under it that
//                                  does not set its own
// The node's transform is translate ∘ rotate ∘ scale (scaled first, translated last), in the
// frame of its parent. A <shape2> is a table with exactly one of
//   circle = r | square = [x, y] | s | polygon = [[x, y], ...] (one loop)
//   | polygon = { points = [[x, y], ...], paths = [[i, j, k, ...], ...] } (loops by index, even-odd)
//   | union = [<shape2>, ...] | difference = [...] | intersection = [...]
// and optionally center = bool (square only), scale = [sx, sy] | s, rotate = degrees (about Z),
// translate = [x, y], fn/fa/fs. TOML inline tables stay on one line (arrays may span lines), so
// a larger tree starts from a [part.csg] table. Example:
//   [part]
//   eps = 1e-6
//   [part.csg]
//   difference = [
//     { box = [40, 30, 5] },
//     { cylinder = { h = 7, r = 4 }, translate = [20, 15, -1], fn = 32 },
//     { rotate_extrude = { shape = { circle = 1, translate = [10, 0] } }, translate = [20, 15, 5] },
//   ]
// Errors name the file, line and column and the key path ("part.csg.difference[1].cylinder.r");
// an unknown key is an error at the key.
//
// Parse* check syntax and values; ReadCsg also runs ValidateCsg (csg.h) on the tree.
#pragma once

#include <string>
#include <string_view>

#include "gbuf/base/status.h"
#include "gbuf/csg.h"

namespace gbuf {

// Parses OpenSCAD .csg text; `name` is used in messages and to resolve import() paths.
Expected<CsgTree> ParseOpenScadCsg(std::string_view text, const std::string& name);
// Parses the TOML form.
Expected<CsgTree> ParseCsgToml(std::string_view text, const std::string& name);
// Reads a .csg or .toml file (by extension, case-insensitive; any other is kUnknownFormat),
// then validates the tree with ValidateCsg.
Expected<CsgTree> ReadCsg(const std::string& path);

}  // namespace gbuf
