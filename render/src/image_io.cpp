#include "render/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "gbuf/file_io.h"

namespace render {

namespace {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

std::string Ext(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

Status WriteOiio(const std::string& path, int w, int h, OIIO::TypeDesc type, const void* data) {
  const std::string tmp = gbuf::TempPathFor(path);
  auto out = OIIO::ImageOutput::create(path);
  if (!out) return {ErrorCode::kFileWrite, "no image writer for this file type: " + OIIO::geterror(), SourceLoc{path}};
  OIIO::ImageSpec spec(w, h, 3, type);
  if (!out->open(tmp, spec) || !out->write_image(type, data) || !out->close()) {
    const std::string why = out->geterror();
    std::remove(tmp.c_str());
    return {ErrorCode::kFileWrite, "cannot write image: " + why, SourceLoc{path}};
  }
  return gbuf::CommitTempFile(tmp, path);
}

Status WritePfm(const Image& img, const std::string& path) {
  std::string bytes = "PF\n" + std::to_string(img.width) + " " + std::to_string(img.height) + "\n-1.0\n";
  const size_t row = static_cast<size_t>(img.width) * 3 * sizeof(float);
  const size_t head = bytes.size();
  bytes.resize(head + row * static_cast<size_t>(img.height));
  for (int y = 0; y < img.height; ++y)  // PFM stores the bottom row first; our row 0 is the top
    std::memcpy(bytes.data() + head + row * static_cast<size_t>(y),
                img.rgb.data() + static_cast<size_t>(img.height - 1 - y) * img.width * 3, row);
  return gbuf::WriteFileAtomic(path, bytes);
}

}  // namespace

double SrgbOetf(double x) {
  if (!(x > 0)) return 0;
  if (x <= 0.0031308) return 12.92 * x;
  return 1.055 * std::pow(x, 1.0 / 2.4) - 0.055;
}

uint8_t ToneMap8(double linear, double exposureStops) {
  const double v = std::clamp(SrgbOetf(linear * std::exp2(exposureStops)), 0.0, 1.0);
  return static_cast<uint8_t>(std::lround(255.0 * v));
}

Status WriteImage(const Image& img, const std::string& path, double exposureStops) {
  const std::string ext = Ext(path);
  if (img.width < 1 || img.height < 1 || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    return {ErrorCode::kInvalidArgument, "image has no pixels", SourceLoc{path}};
  if (ext == ".exr") return WriteOiio(path, img.width, img.height, OIIO::TypeDesc::FLOAT, img.rgb.data());
  if (ext == ".pfm") return WritePfm(img, path);
  if (ext == ".png") {
    std::vector<uint8_t> px(img.rgb.size());
    for (size_t k = 0; k < px.size(); ++k) px[k] = ToneMap8(img.rgb[k], exposureStops);
    return WriteOiio(path, img.width, img.height, OIIO::TypeDesc::UINT8, px.data());
  }
  return {ErrorCode::kUnknownFormat, "image format not supported (use .exr, .pfm or .png): " + path, SourceLoc{path}};
}

gbuf::Expected<Image> ReadImage(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return Status{ErrorCode::kFileOpen, "cannot open image: " + OIIO::geterror(), SourceLoc{path}};
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.nchannels < 3) return Status{ErrorCode::kUnsupported, "image has fewer than 3 channels", SourceLoc{path}};
  Image img;
  img.width = spec.width;
  img.height = spec.height;
  std::vector<float> all(static_cast<size_t>(spec.width) * spec.height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()))
    return Status{ErrorCode::kFileRead, "cannot read image: " + in->geterror(), SourceLoc{path}};
  img.rgb.resize(static_cast<size_t>(img.width) * img.height * 3);
  for (size_t p = 0; p < static_cast<size_t>(img.width) * img.height; ++p)
    for (int c = 0; c < 3; ++c) img.rgb[3 * p + c] = all[p * spec.nchannels + c];
  in->close();
  return img;
}

double SrgbEotf(double v) {
  if (!(v > 0)) return 0;
  if (v <= 0.04045) return v / 12.92;
  return std::pow((v + 0.055) / 1.055, 2.4);
}

gbuf::Expected<std::shared_ptr<const Texture>> ReadTexture(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return Status{ErrorCode::kFileOpen, "cannot open texture: " + OIIO::geterror(), SourceLoc{path}};
  const OIIO::ImageSpec spec = in->spec();
  if (spec.width < 1 || spec.height < 1 || spec.nchannels < 1)
    return Status{ErrorCode::kUnsupported, "texture has no pixels", SourceLoc{path}};
  if (static_cast<int64_t>(spec.width) * spec.height > (int64_t{1} << 28))
    return Status{ErrorCode::kUnsupported, "texture larger than 2^28 texels", SourceLoc{path}};
  std::vector<float> all(static_cast<size_t>(spec.width) * spec.height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()))
    return Status{ErrorCode::kFileRead, "cannot read texture: " + in->geterror(), SourceLoc{path}};
  in->close();
  const bool integer = spec.format.basetype == OIIO::TypeDesc::UINT8 || spec.format.basetype == OIIO::TypeDesc::UINT16 ||
                       spec.format.basetype == OIIO::TypeDesc::INT8 || spec.format.basetype == OIIO::TypeDesc::INT16;
  const std::string cs = spec.get_string_attribute("oiio:ColorSpace");
  const bool srgb = integer && cs != "Linear" && cs != "linear";
  auto tex = std::make_shared<Texture>();
  tex->path = path;
  tex->width = spec.width;
  tex->height = spec.height;
  tex->rgb.resize(static_cast<size_t>(spec.width) * spec.height * 3);
  const int nc = spec.nchannels;
  for (size_t p = 0; p < static_cast<size_t>(spec.width) * spec.height; ++p)
    for (int c = 0; c < 3; ++c) {
      const float v = all[p * static_cast<size_t>(nc) + static_cast<size_t>(nc >= 3 ? c : 0)];
      if (!std::isfinite(v)) return Status{ErrorCode::kNonFinite, "texture has a non-finite texel", SourceLoc{path}};
      tex->rgb[3 * p + static_cast<size_t>(c)] = srgb ? static_cast<float>(SrgbEotf(v)) : v;
    }
  return std::shared_ptr<const Texture>(std::move(tex));
}

}  // namespace render
