#include "gbuf/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "gbuf/file_io.h"

namespace gbuf {

namespace {

std::string Exact(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof(buf), v);  // shortest round-trip form
  return std::string(buf, r.ptr);
}

void PutGrid(OIIO::ImageSpec& spec, const Grid& g) {
  spec.attribute("gbcam:x0", Exact(g.x0));
  spec.attribute("gbcam:y0", Exact(g.y0));
  spec.attribute("gbcam:pitch", Exact(g.h));
  spec.attribute("gbcam:convention", "pixel (i,j) centre = (x0+(i+0.5)*pitch, y0+(j+0.5)*pitch); "
                                     "file row 0 = highest y; units mm");
}

// Writes `nch` interleaved channels (rows already flipped to +Y up) to `path` via a temp file.
Status WriteImage(const std::string& path, int w, int h, int nch, OIIO::TypeDesc type,
                  const void* data, OIIO::ImageSpec spec) {
  const std::string tmp = TempPathFor(path);
  auto out = OIIO::ImageOutput::create(path);  // format from the real extension
  if (!out) {
    DiscardTempFile(tmp);
    return {ErrorCode::kFileWrite, "no image writer for this file type: " + OIIO::geterror(),
            SourceLoc{path}};
  }
  spec.width = w;
  spec.height = h;
  spec.nchannels = nch;
  spec.set_format(type);
  if (!out->open(tmp, spec) || !out->write_image(type, data) || !out->close()) {
    std::string why = out->geterror();
    DiscardTempFile(tmp);
    return {ErrorCode::kFileWrite, "cannot write image: " + why, SourceLoc{path}};
  }
  return CommitTempFile(tmp, path);
}

}  // namespace

Status WriteGBufferExr(const GBuffer& buf, const std::string& path) {
  const Grid& g = buf.grid;
  const int w = g.nx, h = g.ny;
  constexpr int kCh = 6;
  std::vector<float> px(static_cast<size_t>(w) * h * kCh);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      float* p = &px[(static_cast<size_t>(h - 1 - j) * w + i) * kCh];
      const double z = buf.depth.at(i, j);
      p[0] = z == kNoHit ? -std::numeric_limits<float>::infinity() : static_cast<float>(z);
      const Normal3f n = buf.normal.at(i, j);
      p[1] = n.x;
      p[2] = n.y;
      p[3] = n.z;
      p[4] = static_cast<float>(buf.object.at(i, j));
      p[5] = static_cast<float>(buf.face.at(i, j));
    }
  OIIO::ImageSpec spec;
  spec.channelnames = {"Z", "N.X", "N.Y", "N.Z", "object", "face"};
  spec.z_channel = 0;
  PutGrid(spec, g);
  spec.attribute("compression", "zip");
  return WriteImage(path, w, h, kCh, OIIO::TypeDesc::FLOAT, px.data(), spec);
}

Status WritePlanesExr(const std::vector<std::pair<std::string, const Raster<double>*>>& planes,
                      const std::string& path) {
  if (planes.empty()) return {ErrorCode::kInvalidArgument, path + ": no plane to write"};
  const Grid& g = planes.front().second->grid();
  const size_t nc = planes.size() * 2;
  // Two float channels per plane: the value and what float rounding left of it, so a reader
  // that adds them gets the double back to ~1e-14 relative (a saved stock continues exactly).
  std::vector<float> px(static_cast<size_t>(g.size()) * nc);
  OIIO::ImageSpec spec;
  for (size_t c = 0; c < planes.size(); ++c) {
    const Raster<double>& plane = *planes[c].second;
    if (plane.grid().nx != g.nx || plane.grid().ny != g.ny)
      return {ErrorCode::kInvalidArgument, path + ": planes of different sizes"};
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double v = plane.at(i, j);
        const float hi = static_cast<float>(v);
        const size_t k = (static_cast<size_t>(g.ny - 1 - j) * g.nx + i) * nc + 2 * c;
        px[k] = hi;
        px[k + 1] = std::isfinite(v) && std::isfinite(hi) ? static_cast<float>(v - static_cast<double>(hi)) : 0.0f;
      }
    spec.channelnames.push_back(planes[c].first);
    spec.channelnames.push_back(planes[c].first + ".residual");
  }
  PutGrid(spec, g);
  spec.attribute("compression", "zip");
  return WriteImage(path, g.nx, g.ny, static_cast<int>(nc), OIIO::TypeDesc::FLOAT, px.data(), spec);
}

Status WritePlaneExr(const Raster<double>& plane, const std::string& channel,
                     const std::string& path) {
  return WritePlanesExr({{channel, &plane}}, path);
}

Status WriteDepthPng16(const Raster<double>& z, double zLo, double zHi, double empty,
                       const std::string& path) {
  const Grid& g = z.grid();
  std::vector<uint16_t> px(static_cast<size_t>(g.size()), 0);
  const double span = zHi > zLo ? zHi - zLo : 1.0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double v = z.at(i, j);
      if (v == empty || !std::isfinite(v)) continue;
      const double t = std::clamp((v - zLo) / span, 0.0, 1.0);
      px[static_cast<size_t>(g.ny - 1 - j) * g.nx + i] =
          static_cast<uint16_t>(1 + std::lround(t * 65534.0));
    }
  OIIO::ImageSpec spec;
  spec.channelnames = {"Y"};
  PutGrid(spec, g);
  spec.attribute("gbcam:zlo", Exact(zLo));
  spec.attribute("gbcam:zhi", Exact(zHi));
  return WriteImage(path, g.nx, g.ny, 1, OIIO::TypeDesc::UINT16, px.data(), spec);
}

Status WriteRgbPng(const Raster<Rgb8>& img, const std::string& path) {
  const Grid& g = img.grid();
  std::vector<uint8_t> px(static_cast<size_t>(g.size()) * 3);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const Rgb8& c = img.at(i, j);
      uint8_t* p = &px[(static_cast<size_t>(g.ny - 1 - j) * g.nx + i) * 3];
      p[0] = c[0];
      p[1] = c[1];
      p[2] = c[2];
    }
  OIIO::ImageSpec spec;
  spec.channelnames = {"R", "G", "B"};
  return WriteImage(path, g.nx, g.ny, 3, OIIO::TypeDesc::UINT8, px.data(), spec);
}

Expected<Raster<double>> ReadPlaneExr(const std::string& path, const std::string& channel) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return Status(ErrorCode::kFileOpen, "cannot open image: " + OIIO::geterror(), {path});
  const OIIO::ImageSpec& spec = in->spec();
  int ch = -1;
  for (int k = 0; k < spec.nchannels; ++k)
    if (spec.channelnames[static_cast<size_t>(k)] == channel) ch = k;
  if (ch < 0) return Status(ErrorCode::kFileRead, "no channel named '" + channel + "'", {path});
  auto attr = [&](const char* name, double& v) {
    const std::string s = spec.get_string_attribute(name);
    return !s.empty() && std::from_chars(s.data(), s.data() + s.size(), v).ec == std::errc();
  };
  Grid g;
  if (!attr("gbcam:x0", g.x0) || !attr("gbcam:y0", g.y0) || !attr("gbcam:pitch", g.h))
    return Status(ErrorCode::kFileRead, "image has no gbcam grid attributes", {path});
  g.nx = spec.width;
  g.ny = spec.height;
  if (!std::isfinite(g.x0) || !std::isfinite(g.y0) || !(g.h > 0) || !std::isfinite(g.h))
    return Status(ErrorCode::kFileRead, "image has a bad gbcam grid (origin or pitch)", {path});
  GBUF_RETURN_IF_ERROR(g.Validate(int64_t{1} << 28));
  int res = -1;
  for (int k = 0; k < spec.nchannels; ++k)
    if (spec.channelnames[static_cast<size_t>(k)] == channel + ".residual") res = k;
  std::vector<float> px(static_cast<size_t>(g.size())), lo;
  if (!in->read_image(0, 0, ch, ch + 1, OIIO::TypeDesc::FLOAT, px.data()))
    return Status(ErrorCode::kFileRead, "cannot read image: " + in->geterror(), {path});
  if (res >= 0) {
    lo.resize(px.size());
    if (!in->read_image(0, 0, res, res + 1, OIIO::TypeDesc::FLOAT, lo.data()))
      return Status(ErrorCode::kFileRead, "cannot read image: " + in->geterror(), {path});
  }
  Raster<double> r(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const size_t k = static_cast<size_t>(g.ny - 1 - j) * g.nx + i;
      const float v = px[k];
      r.at(i, j) = v == -std::numeric_limits<float>::infinity() ? kNoHit
                   : lo.empty()                                 ? static_cast<double>(v)
                                                                : static_cast<double>(v) + static_cast<double>(lo[k]);
    }
  return r;
}

}  // namespace gbuf
