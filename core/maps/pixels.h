#pragma once
// From image values to the colour features the LUT search compares (paper §4.2-4.3): decoding
// of the explicit input encoding, masks (user, saturated, black, non-finite), camera RGB → XYZ,
// and CIELAB under the broadband light.
#include <optional>
#include <string>
#include <vector>

#include "core/color/camera.h"
#include "core/color/colorimetry.h"
#include "core/io/image_io.h"
#include "core/rig/rig_profile.h"

namespace skin {

struct MaskCounts {
  std::size_t fitted = 0, userMasked = 0, saturated = 0, black = 0, nonFinite = 0;
  std::size_t otherShot = 0;  // masked because the pixel is unusable in the other shot of a pair
  std::size_t masked() const { return userMasked + saturated + black + nonFinite + otherShot; }
};

struct PixelOptions {
  InputEncoding encoding = InputEncoding::Linear;
  double whiteLevel = 1.0;   // decoded value of the perfect white's green (exposure)
  double saturation = 0.98;  // raw value at or above which a pixel is saturated (encoded scale)
  double black = 1e-4;       // decoded value at or below which a pixel is black (all channels)
  // NaN or infinite pixels are an error (a broken file or conversion) unless this asks to mask
  // and count them.
  bool maskNonFinite = false;
  // Throws skin::Error naming the option (as the CLI spells it) and its value when a value makes
  // no sense: a white level that is not a positive finite level, a saturation level that is not
  // positive or lies at or below the black level (every pixel masked), a black level outside
  // [0, 1). decodeImage checks; front ends may check earlier.
  void check() const;
};

// Decodes an RGB(A) image to linear values per the encoding (γ from the rig for Camera) and
// marks the pixels that must not be fitted. mask[p] = 1 fitted, 0 masked. A user mask (alpha
// channel of `image`, or a separate single-channel image) excludes pixels below 0.5.
struct DecodedImage {
  int width = 0, height = 0;
  std::vector<Vec3> rgb;
  std::vector<std::uint8_t> mask;
  MaskCounts counts;
};
DecodedImage decodeImage(const Image& image, const PixelOptions& options, const Vec3& gamma,
                         const Image* userMask = nullptr, const std::string& name = "image");

// The white level must be the shot's: a perfect white's green decodes to 1, so skin (albedo well
// below 1) decodes below 1. Throws naming white-level when more than half of the fitted pixels
// decode brighter than a perfect white (a white level far below the data's, such as 1e-300,
// would otherwise "fit" every pixel at the LUT's brightest entry without a word).
void requireWhiteLevelFits(const DecodedImage& d, const PixelOptions& options,
                           const std::string& name = "image");

// The decoded values as a 3-channel image, multiplied by `scale` (whiteLevel restores the
// camera's scale). Masked pixels are 0, or the raw values of `maskedFrom` when given.
Image toLinearImage(const DecodedImage& d, double scale = 1.0, const Image* maskedFrom = nullptr);

// Display sRGB (linear, Y = 1 white) → XYZ (Y = 100) as seen under a light of white `white`:
// the sRGB matrix, then adaptation from the sRGB D65 white to `white` with the CAT. Used for
// albedo maps and photographs taken as colours under a named illuminant.
Mat3 displaySrgbToXyzUnder(const Vec3& white, const std::string& cat);

// A light by name for reconstructions: W27, W40, W57, Red, Green, Blue (the rig's LEDs),
// d65-metamer (the rig's broadband), or any illuminant name or file.
Spectrum resolveLight(const std::string& spec, const RigProfile& rig, const WavelengthGrid& grid);

}  // namespace skin
