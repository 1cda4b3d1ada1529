// Headless Chromium (Debian's chromium, a test peer: GBCAM_CHROMIUM from CMake's find_program) for
// the tests that open what gbcam writes (report.html, a drawing's SVG) in a browser, and the
// reader of its screenshots (and of our own PNGs to compare them with).
#pragma once

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

// The shell command that runs `chromium` headless with its profile in `profileDir` and then
// `args` (what to do: --screenshot=FILE, --dump-dom, ... and the file:// URL). `timeout 60`: at
// most 60 s, Chromium starts in a few seconds; the flags keep it off the (closed) network and
// away from any user's profile.
inline std::string HeadlessChromium(const std::string& chromium, const std::string& profileDir, const std::string& args) {
  return "timeout 60 " + chromium +
         " --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking"
         " --disable-component-update --disable-sync --hide-scrollbars --user-data-dir=" +
         profileDir + " " + args;
}

// An image file (a PNG) as 8-bit RGB, rows from the top: grey is spread to three channels and
// alpha dropped. False when it does not open or read.
inline bool ReadRgb(const std::string& path, std::vector<uint8_t>& rgb, int& w, int& h) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return false;
  const OIIO::ImageSpec& spec = in->spec();
  w = spec.width;
  h = spec.height;
  std::vector<uint8_t> all(static_cast<size_t>(w) * h * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, all.data())) return false;
  rgb.resize(static_cast<size_t>(w) * h * 3);
  for (size_t k = 0; k < static_cast<size_t>(w) * h; ++k)
    for (int c = 0; c < 3; ++c) rgb[3 * k + c] = all[k * spec.nchannels + std::min(c, spec.nchannels - 1)];
  return true;
}
