// Writing rendered images (OpenImageIO, private to this unit). Every writer goes through a
// temporary file in the same folder and a rename, so a failure never leaves a partial file.
//
// Formats, by the path's extension:
//   .exr  linear float RGB (the radiance as rendered; the reference for comparisons)
//   .pfm  linear float RGB, Portable Float Map (little-endian, rows stored bottom-up)
//   .png  8-bit sRGB, tone-mapped: v = round(255 · clamp(OETF(2^exposure · x), 0, 1)) per channel,
//         OETF the sRGB transfer function (12.92·x below 0.0031308, else 1.055·x^(1/2.4) − 0.055);
//         values above 1 after the exposure clip (no highlight roll-off: what is clipped is
//         visibly flat white, nothing is silently compressed).
#pragma once

#include <memory>
#include <string>

#include "render/renderer.h"

namespace render {

double SrgbOetf(double linear);

// 8-bit tone-mapped value of one linear channel (the PNG's rule above).
uint8_t ToneMap8(double linear, double exposureStops);

gbuf::Status WriteImage(const Image& img, const std::string& path, double exposureStops = 0);

// Reads a linear float image back (.exr or .pfm), 3 channels, row 0 at the top.
gbuf::Expected<Image> ReadImage(const std::string& path);

double SrgbEotf(double encoded);  // the inverse of SrgbOetf

// Reads an image as a texture (any format OpenImageIO reads: PNG, JPEG, TIFF, EXR, ...): 8- and
// 16-bit integer files are sRGB-encoded (decoded with the sRGB EOTF unless the file says it is
// linear), float files are linear. Grey images give three equal channels; alpha is ignored.
gbuf::Expected<std::shared_ptr<const Texture>> ReadTexture(const std::string& path);

}  // namespace render
