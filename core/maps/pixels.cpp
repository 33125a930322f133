#include "core/maps/pixels.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "core/color/cat.h"
#include "core/jobs/job.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

void PixelOptions::check() const {
  // Every decoded value is divided by the white level: it must be a positive, finite level.
  if (!(whiteLevel > 0) || !std::isfinite(whiteLevel))
    fail("fit option white-level = ", whiteLevel, ": expected a positive finite level (the value ",
         "a perfect white's green has in the shot)");
  // NaN compares false and would mark nothing saturated; 0 or below marks every pixel.
  if (!(saturation > 0) || !std::isfinite(saturation))
    fail("fit option saturation = ", saturation,
         ": expected a positive finite raw value (at or above it a pixel is saturated)");
  if (!(black >= 0 && black < 1))
    fail("fit option black = ", black, ": expected a decoded level in [0, 1)");
  // A saturation level that decodes at or below the black level leaves no pixel both unsaturated
  // and lit. (The camera encoding's γ is the rig's, so only linear and sRGB are checked here.)
  const double decoded = encoding == InputEncoding::Linear ? saturation
                         : encoding == InputEncoding::Srgb ? srgbDecode(std::min(saturation, 1.0))
                                                           : 1.0;
  if (encoding != InputEncoding::Camera && decoded / whiteLevel <= black)
    fail("fit option saturation = ", saturation, " decodes to ", decoded / whiteLevel,
         " of the white level ", whiteLevel, ", at or below the black level ", black,
         ": every pixel would be masked");
}

void requireWhiteLevelFits(const DecodedImage& d, const PixelOptions& o, const std::string& name) {
  std::size_t brighter = 0;
  for (std::size_t p = 0; p < d.rgb.size(); ++p) brighter += d.mask[p] && d.rgb[p][1] > 1.0;
  // Highlights may pass the white; most of the skin may not.
  if (d.counts.fitted > 0 && 2 * brighter > d.counts.fitted)
    fail("fit option white-level = ", o.whiteLevel, ": ", brighter, " of the ", d.counts.fitted,
         " pixels of the ", name, " decode brighter than a perfect white; give the value a ",
         "perfect white's green has in the shot");
}

DecodedImage decodeImage(const Image& image, const PixelOptions& o, const Vec3& gamma,
                         const Image* userMask, const std::string& name) {
  o.check();
  if (image.channels < 3)
    fail(name, ": needs at least three colour channels, has ", image.channels);
  if (userMask && (userMask->width != image.width || userMask->height != image.height))
    fail(name, ": the mask is ", userMask->width, "x", userMask->height, " but the image is ",
         image.width, "x", image.height);
  DecodedImage d;
  d.width = image.width;
  d.height = image.height;
  assignLarge(d.rgb, image.pixelCount(), Vec3(Vec3::Zero()));  // masked pixels stay black
  assignLarge(d.mask, image.pixelCount(), std::uint8_t{1});
  const int alpha = image.channels >= 4 ? image.channelIndex("A") : -1;
  // In parallel: a pixel writes only its own values; the counts are summed per chunk (in any
  // order: sums and the minimum do not depend on it).
  std::size_t firstNonFinite = image.pixelCount();
  std::mutex merge;
  parallelFor(image.pixelCount(), [&](std::size_t begin, std::size_t end) {
    MaskCounts counts;
    std::size_t chunkFirstNonFinite = image.pixelCount();
    for (std::size_t p = begin; p < end; ++p) {
      const Vec3 raw(image.at(p, 0), image.at(p, 1), image.at(p, 2));
      bool user = alpha >= 0 && image.at(p, alpha) < 0.5f;
      if (userMask) user = user || userMask->at(p, 0) < 0.5f;
      if (user) {
        d.mask[p] = 0;
        ++counts.userMasked;
        continue;
      }
      if (!std::isfinite(raw[0]) || !std::isfinite(raw[1]) || !std::isfinite(raw[2])) {
        d.mask[p] = 0;
        ++counts.nonFinite;
        chunkFirstNonFinite = std::min(chunkFirstNonFinite, p);
        continue;
      }
      if (raw.maxCoeff() >= o.saturation) {
        d.mask[p] = 0;
        ++counts.saturated;
        continue;
      }
      Vec3 lin = Vec3::Zero();
      for (int c = 0; c < 3; ++c) {
        const double v = std::max(0.0, raw[c]);
        switch (o.encoding) {
          case InputEncoding::Linear:
            lin[c] = v;
            break;
          case InputEncoding::Srgb:
            lin[c] = srgbDecode(v);
            break;
          case InputEncoding::Camera:
            lin[c] = std::pow(v, 1.0 / gamma[c]);
            break;
        }
      }
      lin /= o.whiteLevel;
      if (lin.maxCoeff() <= o.black) {
        d.mask[p] = 0;
        ++counts.black;
        continue;
      }
      d.rgb[p] = lin;
      ++counts.fitted;
    }
    std::lock_guard lock(merge);
    d.counts.fitted += counts.fitted;
    d.counts.userMasked += counts.userMasked;
    d.counts.saturated += counts.saturated;
    d.counts.black += counts.black;
    d.counts.nonFinite += counts.nonFinite;
    firstNonFinite = std::min(firstNonFinite, chunkFirstNonFinite);
  });
  if (d.counts.nonFinite > 0 && !o.maskNonFinite)
    fail(name, ": ", d.counts.nonFinite, " pixels are NaN or infinite (the first at x ",
         firstNonFinite % static_cast<std::size_t>(image.width), ", y ",
         firstNonFinite / static_cast<std::size_t>(image.width),
         "); mask them with --mask-nonfinite");
  return d;
}

Image toLinearImage(const DecodedImage& d, double scale, const Image* maskedFrom) {
  Image out;
  out.width = d.width;
  out.height = d.height;
  out.channels = 3;
  out.channelNames = {"R", "G", "B"};
  resizeLarge(out.pixels, d.rgb.size() * 3);
  parallelFor(d.rgb.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i)
      for (int c = 0; c < 3; ++c)
        out.pixels[i * 3 + static_cast<std::size_t>(c)] =
            !d.mask[i] && maskedFrom ? maskedFrom->at(i, c)
                                     : static_cast<float>(d.rgb[i][c] * scale);
  });
  return out;
}

Mat3 displaySrgbToXyzUnder(const Vec3& white, const std::string& cat) {
  Mat3 srgb;
  for (int c = 0; c < 3; ++c) srgb.col(c) = linearSrgbToXyz(Vec3::Unit(c)) * 100.0;
  return adaptationMatrix(parseCatMethod(cat), linearSrgbToXyz(Vec3::Ones()) * 100.0, white) * srgb;
}

Spectrum resolveLight(const std::string& spec, const RigProfile& rig, const WavelengthGrid& grid) {
  for (const char* led : kLedNames)
    if (spec == led) return rig.ledSpectrum(spec, grid);
  if (spec == "d65-metamer") return rig.broadbandSpectrum(grid);
  return loadIlluminant(spec, grid);
}

}  // namespace skin
