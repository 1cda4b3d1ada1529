// Checksums of the exact inverse offset (plain main, not a test: the figures have no independent
// source; they show that a change meant to keep the arithmetic, such as issue 19's split of
// exact_offset.cpp by phase, keeps every sample to the last bit). For each part and each of six
// 6 mm cutters it prints the plain sum of the CL grid (%.17g) and an FNV-1a hash of the samples'
// bits: run it before and after the change (also with GBCAM_NO_AVX2=1 for the two-lane kernels)
// and diff the outputs.
//
//   exact_offset_checksum [PITCH_MM] [MESH.stl ...]
// The bunny (npm stl-models, 100 mm, Y up) and the gearwheel (60 mm) always; every further mesh
// as read (e.g. OpenSCAD's exports of samples/csg), on a grid 2 mm beyond its box at 3 × PITCH.
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "cam/exact_offset.h"
#include "gbuf/mesh_io.h"

namespace {

struct Named {
  const char* name;
  cam::Profile prof;
};

std::vector<Named> Tools() {
  return {{"ball", cam::Profile::Ball(3)},          {"flat", cam::Profile::Flat(3)},
          {"bull", cam::Profile::Bull(3, 1)},       {"vee90", cam::Profile::Vee(3, 90, 0)},
          {"vee60-tip", cam::Profile::Vee(3, 60, 1)}, {"taperball", cam::Profile::TaperBall(3, 10, 1)}};
}

bool Load(const std::string& path, const gbuf::Placement* place, gbuf::Mesh& out) {
  auto f = gbuf::ReadMesh(path);
  if (!f) {
    std::fprintf(stderr, "%s\n", f.status().ToString().c_str());
    return false;
  }
  out = place ? gbuf::Place(f->mesh, *place) : f->mesh;
  return true;
}

void Report(const char* part, const gbuf::Mesh& mesh, const gbuf::Grid& g, double floorZ) {
  for (const Named& t : Tools()) {
    const gbuf::Raster<double> cl = cam::InverseOffsetExact(mesh, t.prof, g, floorZ);
    double sum = 0;
    uint64_t hash = 1469598103934665603ull;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double v = cl.at(i, j);
        sum += v;
        uint64_t bits;
        std::memcpy(&bits, &v, sizeof bits);
        for (int k = 0; k < 8; ++k) hash = (hash ^ ((bits >> (8 * k)) & 0xff)) * 1099511628211ull;
      }
    std::printf("%-10s %-10s %5d x %-5d sum %.17g  fnv %016" PRIx64 "\n", part, t.name, g.nx, g.ny, sum, hash);
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const double h = argc > 1 ? std::atof(argv[1]) : 0.1;
  if (!(h > 0)) {
    std::fprintf(stderr, "pitch must be > 0 mm, got %s\n", argv[1]);
    return 2;
  }
  const std::string dir = GBCAM_STL_MODELS_DIR;
  gbuf::Placement bunny{gbuf::UpAxis::kY, 1.0, 100, true}, gear{gbuf::UpAxis::kZ, 1.0, 60, true};
  for (int which = 0; which < 2; ++which) {
    gbuf::Mesh m;
    if (!Load(dir + (which == 0 ? "/objects/bunny.bin.stl" : "/objects/gearwheel.bin.stl"), which == 0 ? &bunny : &gear, m))
      return 1;
    const gbuf::Bbox3 bb = m.Bounds();
    Report(which == 0 ? "bunny" : "gearwheel", m, gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), h),
           bb.min.z());
  }
  for (int a = 2; a < argc; ++a) {
    gbuf::Mesh m;
    if (!Load(argv[a], nullptr, m)) return 1;
    const gbuf::Bbox3 bb = m.Bounds();
    std::string name = argv[a];
    name = name.substr(name.find_last_of('/') + 1);
    Report(name.c_str(), m, gbuf::Grid::Covering(bb.min.x() - 2, bb.min.y() - 2, bb.max.x() + 2, bb.max.y() + 2, 3 * h),
           bb.min.z());
  }
  return 0;
}
