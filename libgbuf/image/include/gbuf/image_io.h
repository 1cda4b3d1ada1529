// Image I/O unit (OpenImageIO, private): G-buffers and pictures to files. Every writer goes
// through a temporary file and a rename, so a failure never leaves a partial image behind.
// Images are written with +Y up (row 0 of the file is the highest y), as a person expects.
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "gbuf/image_ops.h"

namespace gbuf {

// Multi-channel float EXR: Z (depth, −inf where no hit), N.X N.Y N.Z, object, face; the grid
// (origin, pitch) is stored in the header as gbcam:x0, gbcam:y0, gbcam:pitch.
Status WriteGBufferExr(const GBuffer& buf, const std::string& path);

// A float EXR of one plane with the same header (CL maps, stock, deviation): channel `channel`,
// and `channel.residual` = value − float(value), so ReadPlaneExr gives the double back to ~1e-14
// relative (a saved stock carries on exactly).
Status WritePlaneExr(const Raster<double>& plane, const std::string& channel, const std::string& path);
// Several planes of one grid in one file, each as `name` and `name.residual`.
Status WritePlanesExr(const std::vector<std::pair<std::string, const Raster<double>*>>& planes,
                      const std::string& path);

// 16-bit grey PNG: zLo → 1, zHi → 65535 linearly, cells equal to `empty` → 0 (black).
Status WriteDepthPng16(const Raster<double>& z, double zLo, double zHi, double empty,
                       const std::string& path);

Status WriteRgbPng(const Raster<Rgb8>& img, const std::string& path);

// A one-plane EXR as WritePlaneExr writes it (channels `channel` and `channel.residual`, the grid in
// the header), written a strip of rows at a time, so a map larger than memory never lies whole in
// it: rows go in file order, the highest y first (row grid.ny − 1, then down). Written to a
// temporary file; Close renames it into place, and a writer dropped without Close removes it.
// `attributes` are extra string attributes of the header (e.g. a tile's place in its map). Not
// thread-safe; one writer per file.
class PlaneExrWriter {
 public:
  static Expected<std::unique_ptr<PlaneExrWriter>> Open(const std::string& path, const Grid& grid,
                                                        const std::string& channel,
                                                        const std::vector<std::pair<std::string, std::string>>& attributes = {});
  ~PlaneExrWriter();
  // The next rows: `strip` covers whole rows [j0, j0 + strip.ny) of the grid (nx as the grid's),
  // and j0 + strip.ny must be the lowest row written so far (grid.ny at first).
  Status WriteRows(int j0, const Raster<double>& strip);
  // The next file rows as stored: `n` rows of nx (value, residual) float pairs, file order.
  Status WriteRawRows(const float* pairs, int n);
  Status Close();  // kFileWrite unless every row was written
  int rowsLeft() const { return nextFileRow_ < ny_ ? ny_ - nextFileRow_ : 0; }

 private:
  PlaneExrWriter() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int nx_ = 0, ny_ = 0, nextFileRow_ = 0;
};

// Reads such a file a file row at a time (the merge of tiles): its grid, header attributes and
// its (value, residual) float pairs exactly as stored.
class PlaneExrReader {
 public:
  static Expected<std::unique_ptr<PlaneExrReader>> Open(const std::string& path, const std::string& channel);
  ~PlaneExrReader();
  const Grid& grid() const { return grid_; }
  std::string Attribute(const std::string& name) const;  // "" when absent
  // File row `fileRow` (0 = the highest y) into nx pairs.
  Status ReadRawRow(int fileRow, float* pairs);

 private:
  PlaneExrReader() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Grid grid_;
};

// Reads back a plane written by WritePlaneExr / WriteGBufferExr (channel by name), with its grid.
Expected<Raster<double>> ReadPlaneExr(const std::string& path, const std::string& channel);

}  // namespace gbuf
