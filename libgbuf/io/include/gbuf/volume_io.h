// Volume I/O unit: NRRD (.nrrd, .nhdr with a detached data file; raw or gzip) to and from a
// Volume. Part of the `gbuf::io` target (zlib).
#pragma once

#include <string>

#include "gbuf/base/status.h"
#include "gbuf/volume.h"

namespace gbuf {

// Reads .nrrd or .nhdr. Errors name the file, the header line and the field; on error no
// volume. The world frame is the file's `space` as written (no LPS/RAS conversion): axis-
// aligned `space directions` may permute and reverse the axes, and the samples are reordered
// so that x runs fastest with positive spacings. Samples become float (integers beyond 2^24
// round). The file holds no iso-value: `iso` keeps its default, which the caller sets.
// Key/value lines (`key:=value`) and descriptive fields (units, labels, kinds...) are ignored.
// Limits: at most 2^31 − 1 samples; `byte skip` only with raw data.
Expected<Volume> ReadNrrd(const std::string& path);
// Writes a .nrrd (float, host byte order, gzip or raw) atomically: samples, spacing and
// origin, which ReadNrrd reads back bit for bit; not `iso` or `source`. For samples and tests.
Status WriteNrrd(const Volume& v, const std::string& path, bool gzip = true);

}  // namespace gbuf
