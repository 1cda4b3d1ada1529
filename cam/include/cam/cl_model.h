// The CL model: one interface behind every command and strategy for where the tool tip may go
// (CL-model issue). It answers a point (At), a straight move (ChordGouge: how deep the tool cuts
// into the model along it) and a whole grid (Map), and says what it is and how far its answers
// may stray from exact drop-cutter on the part.
//
//   exact      the part's mesh itself: At and ChordGouge by exact drop-cutter and the exact gouge
//              of a move (cam::MeshSampler), Map by the exact inverse offset (cam/exact_offset.h),
//              equal to drop-cutter at every sample up to rounding. A CSG part is meshed (CGAL,
//              by the caller) with the tool held its tessellation bound δ off the mesh: never
//              below the part's exact CL, at most 2δ above it.
//   certified  a conservative depth plane (the highest point of the part over each pixel cell)
//              with the tool widened by the cell's half diagonal: never below exact drop-cutter,
//              above it by up to h·(½ + √½) horizontally on steep faces. What volumes get (their
//              conservative plane is exact), and CSG parts where no mesh can be made.
//   sampled    the point-sampled depth plane: never above exact, below it (a gouge) between
//              samples by an amount nothing bounds. Kept as the measured baseline.
//
// The spelling is the same on every command and in job files: --cl exact|certified|sampled,
// cl = "exact" | "certified" | "sampled".
//
// A tool is a composite: the cutting profile, and the shank and holder as flat rings lifted by
// their heights where they are wider than what is below them (MakeToolClModel). Every part of it
// is a ClModel over the same source; the composite's At and Map are the highest tip any part
// allows, its ChordGouge the deepest cut any part makes.
//
// Thread safety: immutable after construction; every method may run concurrently. Sources
// (meshes, planes) are held by reference and must outlive the models.
#pragma once

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cam/cutter.h"
#include "cam/exact_offset.h"
#include "cam/inverse_offset.h"
#include "gbuf/base/status.h"
#include "gbuf/contours.h"
#include "gbuf/mesh.h"
#include "gbuf/raster.h"

namespace cam {

enum class ClKind { kExact, kCertified, kSampled };

// "exact", "certified", "sampled".
const char* ClKindName(ClKind k);
// The inverse of ClKindName; an error naming the three spellings otherwise.
gbuf::Expected<ClKind> ParseClKind(std::string_view s);

// How far a model's CL may stray from exact drop-cutter on the part, mm: it lies in
// [exact − belowMm, exact + aboveMm]. +∞ where nothing bounds that side (sampled: below;
// certified on faces steeper than the model resolves: above).
struct ClBound {
  double belowMm = 0;
  double aboveMm = 0;
  std::string what;  // one line: where the bound comes from, for reports
};

class ClModel : public ClSampler {
 public:
  virtual ClKind kind() const = 0;
  virtual ClBound bound() const = 0;
  // The CL at every pixel centre of `grid`, never below the floor; with `where` (a mask on the
  // same grid), only there and NaN elsewhere. The default samples At in parallel; the exact model
  // runs the exact inverse offset.
  virtual gbuf::Raster<double> Map(const gbuf::Grid& grid, const gbuf::Mask* where = nullptr) const;
  // The samples of window `win` of `grid` as Map(grid) gives them, to the last bit (a tile of a map
  // computed in pieces; the raster's grid is grid.Sub of the window). The default samples At at the
  // whole grid's coordinates; the exact model runs the exact inverse offset on the window.
  virtual gbuf::Raster<double> MapWindow(const gbuf::Grid& grid, const GridWindow& win) const;
};

// Exact: drop-cutter against a mesh. `prof` is the tool as it should be kept off the mesh (the
// cutter, offset by the stock to leave and by δ for a CSG mesh); `deltaMm` is that δ (0 for a
// mesh part), reported in the bound.
class MeshClModel final : public ClModel {
 public:
  MeshClModel(const gbuf::Mesh& mesh, Profile prof, double floorZ, double deltaMm = 0);
  ~MeshClModel() override;
  double At(double x, double y) const override;
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  gbuf::Raster<double> Map(const gbuf::Grid& grid, const gbuf::Mask* where = nullptr) const override;
  gbuf::Raster<double> MapWindow(const gbuf::Grid& grid, const GridWindow& win) const override;
  ClKind kind() const override { return ClKind::kExact; }
  ClBound bound() const override;

 private:
  const gbuf::Mesh& mesh_;
  Profile prof_;
  double floor_, delta_;
  std::unique_ptr<ClSampler> sampler_;  // MeshSampler
};

// Certified or sampled: a depth plane (`depth`: the conservative max plane for certified, the
// point samples for sampled) and the tool (widened by `widenMm`, the cell's half diagonal plus
// slack, for certified).
class DepthClModel final : public ClModel {
 public:
  DepthClModel(const gbuf::Raster<double>& depth, const Profile& prof, double floorZ, ClKind kind, double widenMm);
  double At(double x, double y) const override;
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  gbuf::Raster<double> Map(const gbuf::Grid& grid, const gbuf::Mask* where = nullptr) const override;
  ClKind kind() const override { return kind_; }
  ClBound bound() const override;

 private:
  const gbuf::Raster<double>& depth_;
  Profile prof_;
  double floor_;
  ClKind kind_;
  double widen_;
};

// A model lifted by `liftMm`: what carries the cutter above its flutes (a shank or holder ring)
// must clear the part, so its tip may go no lower than base − lift.
class LiftedClModel final : public ClModel {
 public:
  LiftedClModel(const ClModel& base, double liftMm) : base_(base), lift_(liftMm) {}
  double At(double x, double y) const override { return base_.At(x, y) - lift_; }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  gbuf::Raster<double> Map(const gbuf::Grid& grid, const gbuf::Mask* where = nullptr) const override;
  gbuf::Raster<double> MapWindow(const gbuf::Grid& grid, const GridWindow& win) const override;
  ClKind kind() const override { return base_.kind(); }
  ClBound bound() const override { return base_.bound(); }

 private:
  const ClModel& base_;
  double lift_;
};

// The highest tip any part allows; the deepest cut any part makes. Its kind is the weakest of
// its parts' (sampled < certified < exact) and its bound the widest.
class MaxClModel final : public ClModel {
 public:
  explicit MaxClModel(std::vector<const ClModel*> parts) : parts_(std::move(parts)) {}
  double At(double x, double y) const override;
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  gbuf::Raster<double> Map(const gbuf::Grid& grid, const gbuf::Mask* where = nullptr) const override;
  gbuf::Raster<double> MapWindow(const gbuf::Grid& grid, const GridWindow& win) const override;
  ClKind kind() const override;
  ClBound bound() const override;

 private:
  std::vector<const ClModel*> parts_;
};

// What a part offers a CL model of each kind (all held by reference).
struct ClSource {
  const gbuf::Mesh* mesh = nullptr;  // exact: the part's mesh (a CSG part's CGAL mesh)
  double meshDeltaMm = 0;            // how far that mesh may stray from the part (CSG: δ)
  const gbuf::Raster<double>* depthHi = nullptr;  // certified: the conservative max plane
  const gbuf::Raster<double>* depth = nullptr;    // sampled: the point samples
  double floorZ = 0;                 // where the tool touches nothing
  double topZ = std::numeric_limits<double>::infinity();  // the part's highest point (rings lifted
                                     // above it by more than topZ − floorZ can never bind)
};

// The kinds a source supports, best first (exact, certified, sampled).
std::vector<ClKind> ClKindsOf(const ClSource& src);

// A tool as a CL model: the cutting profile `cut` (the cutter offset or widened for a stock to
// leave) with its tip kept `raiseMm` higher (an axial stock to leave), and the shank and holder
// rings of `tool` where wider than what is below them (flat discs lifted by the flute length and
// the reach), left out where they cannot bind (lifted by more than the part is tall). Owns its
// parts.
struct ToolClModel {
  std::vector<std::unique_ptr<ClModel>> owned;
  std::vector<const ClModel*> parts;  // what `all` takes the max of: the cutter first, then rings
  std::unique_ptr<ClModel> all;
  const ClModel& model() const { return *all; }
  bool shankRing = false, holderRing = false;  // which rings the model keeps off the part
};

// kInvalidArgument when the source lacks what `kind` needs (a volume has no mesh for exact).
gbuf::Expected<ToolClModel> MakeToolClModel(const ClSource& src, ClKind kind, const Cutter& tool, const Profile& cut,
                                            double raiseMm = 0);

}  // namespace cam
