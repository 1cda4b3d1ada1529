// Mesh I/O unit: STL (ASCII and binary), OBJ, OFF and PLY (ASCII and binary) into a Mesh.
//
// Coordinates are read as double (OpenMesh 9 reads every format through float: measured here,
// 100000.123456789 comes back as 100000.125, a 2 µm error that breaks results relative to a
// part placed far from the origin). The readers are strict: a file that breaks its format's
// grammar, holds a NaN/inf coordinate, refers to a missing vertex or has no triangle is an error
// naming the file, the line (text) or triangle (binary) and the rule. Things a CAM engineer
// should know but that do not stop the job (degenerate triangles, normals that disagree with
// the winding, a binary STL whose header begins with "solid") are warnings.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "gbuf/base/status.h"
#include "gbuf/mesh.h"

namespace gbuf {

enum class MeshFormat { kAuto, kStl, kObj, kOff, kPly };

struct MeshFile {
  Mesh mesh;
  std::string format;  // "stl-binary", "stl-ascii", "obj", "off", "ply-ascii", "ply-binary-le"...
  std::vector<std::string> warnings;
  int64_t polygonsSplit = 0;  // faces with more than 3 vertices, split into triangle fans
};

// Reads `path`; the format comes from the extension, or from the content when unknown.
Expected<MeshFile> ReadMesh(const std::string& path, MeshFormat format = MeshFormat::kAuto);

// Same, from bytes already in memory; `name` is used in messages (fuzzers and tests use this).
Expected<MeshFile> ParseMesh(std::string_view data, const std::string& name, MeshFormat format);

// Binary STL (float coordinates: a lossy export for viewers and other tools). Written to a
// temporary file and renamed, so a failure never leaves a half-written file at `path`.
Status WriteStlBinary(const Mesh& mesh, const std::string& path);

}  // namespace gbuf
