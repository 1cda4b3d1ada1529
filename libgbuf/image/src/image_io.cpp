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

// ---- streaming one-plane EXR ----

struct PlaneExrWriter::Impl {
  std::string path, tmp;
  std::unique_ptr<OIIO::ImageOutput> out;
  bool open = false;
  ~Impl() {
    if (open) {
      out->close();
      std::remove(tmp.c_str());
    }
  }
};

PlaneExrWriter::~PlaneExrWriter() = default;

Expected<std::unique_ptr<PlaneExrWriter>> PlaneExrWriter::Open(
    const std::string& path, const Grid& grid, const std::string& channel,
    const std::vector<std::pair<std::string, std::string>>& attributes) {
  GBUF_RETURN_IF_ERROR(grid.Validate());
  std::unique_ptr<PlaneExrWriter> w(new PlaneExrWriter());
  w->impl_ = std::make_unique<Impl>();
  Impl& I = *w->impl_;
  I.path = path;
  I.tmp = TempPathFor(path);
  I.out = OIIO::ImageOutput::create(path);
  if (!I.out)
    return Status(ErrorCode::kFileWrite, "no image writer for this file type: " + OIIO::geterror(), SourceLoc{path});
  OIIO::ImageSpec spec(grid.nx, grid.ny, 2, OIIO::TypeDesc::FLOAT);
  spec.channelnames = {channel, channel + ".residual"};
  PutGrid(spec, grid);
  for (const auto& [k, v] : attributes) spec.attribute(k, v);
  spec.attribute("compression", "zip");
  if (!I.out->open(I.tmp, spec)) {
    std::remove(I.tmp.c_str());
    return Status(ErrorCode::kFileWrite, "cannot write image: " + I.out->geterror(), SourceLoc{path});
  }
  I.open = true;
  w->nx_ = grid.nx;
  w->ny_ = grid.ny;
  return w;
}

Status PlaneExrWriter::WriteRawRows(const float* pairs, int n) {
  Impl& I = *impl_;
  if (!I.open) return {ErrorCode::kFileWrite, "image already closed", SourceLoc{I.path}};
  if (n < 0 || nextFileRow_ + n > ny_) return {ErrorCode::kInvalidArgument, "more rows than the image has", SourceLoc{I.path}};
  if (n > 0 && !I.out->write_scanlines(nextFileRow_, nextFileRow_ + n, 0, OIIO::TypeDesc::FLOAT, pairs))
    return {ErrorCode::kFileWrite, "cannot write image: " + I.out->geterror(), SourceLoc{I.path}};
  nextFileRow_ += n;
  return {};
}

Status PlaneExrWriter::WriteRows(int j0, const Raster<double>& strip) {
  const Grid& s = strip.grid();
  if (s.nx != nx_ || j0 < 0 || j0 + s.ny != ny_ - nextFileRow_)
    return {ErrorCode::kInvalidArgument, "rows out of order or of the wrong width (want the rows just below those written)",
            SourceLoc{impl_->path}};
  std::vector<float> px(static_cast<size_t>(s.size()) * 2);
  for (int j = 0; j < s.ny; ++j)  // file order: the strip's highest row first
    for (int i = 0; i < s.nx; ++i) {
      const double v = strip.at(i, j);
      const float hi = static_cast<float>(v);  // as WritePlanesExr
      const size_t k = (static_cast<size_t>(s.ny - 1 - j) * s.nx + i) * 2;
      px[k] = hi;
      px[k + 1] = std::isfinite(v) && std::isfinite(hi) ? static_cast<float>(v - static_cast<double>(hi)) : 0.0f;
    }
  return WriteRawRows(px.data(), s.ny);
}

Status PlaneExrWriter::Close() {
  Impl& I = *impl_;
  if (!I.open) return {ErrorCode::kFileWrite, "image already closed", SourceLoc{I.path}};
  if (nextFileRow_ != ny_)
    return {ErrorCode::kFileWrite, "image closed with " + std::to_string(ny_ - nextFileRow_) + " rows unwritten", SourceLoc{I.path}};
  I.open = false;
  if (!I.out->close()) {
    std::remove(I.tmp.c_str());
    return {ErrorCode::kFileWrite, "cannot write image: " + I.out->geterror(), SourceLoc{I.path}};
  }
  return CommitTempFile(I.tmp, I.path);
}

struct PlaneExrReader::Impl {
  std::unique_ptr<OIIO::ImageInput> in;
  std::string path;
  int ch = 0;
  std::vector<float> row;
};

PlaneExrReader::~PlaneExrReader() = default;

Expected<std::unique_ptr<PlaneExrReader>> PlaneExrReader::Open(const std::string& path, const std::string& channel) {
  std::unique_ptr<PlaneExrReader> r(new PlaneExrReader());
  r->impl_ = std::make_unique<Impl>();
  Impl& I = *r->impl_;
  I.path = path;
  I.in = OIIO::ImageInput::open(path);
  if (!I.in) return Status(ErrorCode::kFileOpen, "cannot open image: " + OIIO::geterror(), {path});
  const OIIO::ImageSpec& spec = I.in->spec();
  int ch = -1, res = -1;
  for (int k = 0; k < spec.nchannels; ++k) {
    if (spec.channelnames[static_cast<size_t>(k)] == channel) ch = k;
    if (spec.channelnames[static_cast<size_t>(k)] == channel + ".residual") res = k;
  }
  if (ch < 0 || res != ch + 1)
    return Status(ErrorCode::kFileRead, "no channels '" + channel + "' and '" + channel + ".residual' side by side", {path});
  I.ch = ch;
  auto attr = [&](const char* name, double& v) {
    const std::string s = spec.get_string_attribute(name);
    return !s.empty() && std::from_chars(s.data(), s.data() + s.size(), v).ec == std::errc();
  };
  Grid& g = r->grid_;
  if (!attr("gbcam:x0", g.x0) || !attr("gbcam:y0", g.y0) || !attr("gbcam:pitch", g.h))
    return Status(ErrorCode::kFileRead, "image has no gbcam grid attributes", {path});
  g.nx = spec.width;
  g.ny = spec.height;
  GBUF_RETURN_IF_ERROR(g.Validate());
  return r;
}

std::string PlaneExrReader::Attribute(const std::string& name) const {
  return impl_->in->spec().get_string_attribute(name);
}

Status PlaneExrReader::ReadRawRow(int fileRow, float* pairs) {
  Impl& I = *impl_;
  if (fileRow < 0 || fileRow >= grid_.ny) return {ErrorCode::kInvalidArgument, "row outside the image", {I.path}};
  if (!I.in->read_scanlines(0, 0, fileRow, fileRow + 1, 0, I.ch, I.ch + 2, OIIO::TypeDesc::FLOAT, pairs))
    return {ErrorCode::kFileRead, "cannot read image: " + I.in->geterror(), {I.path}};
  return {};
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
