// Image I/O unit (OpenImageIO, private): G-buffers and pictures to files. Every writer goes
// through a temporary file and a rename, so a failure never leaves a partial image behind.
// Images are written with +Y up (row 0 of the file is the highest y), as a person expects.
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"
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

// Reads back a plane written by WritePlaneExr / WriteGBufferExr (channel by name), with its grid.
Expected<Raster<double>> ReadPlaneExr(const std::string& path, const std::string& channel);

}  // namespace gbuf
