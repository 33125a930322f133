#pragma once
// Perceptually uniform colormaps for scalar maps, built here rather than copied: each is a
// polyline in CIELAB (D65) sampled at 256 equal ΔE76 steps, with lightness monotonic for the
// sequential maps and symmetric about a light centre for the diverging one. Every control point
// and every segment lies inside the sRGB gamut, so no entry is clipped (tests check both).
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/color/conversions.h"

namespace skin {

struct Colormap {
  std::string name;
  std::string description;
  bool diverging = false;
  std::vector<Vec3> controlLab;                        // the polyline, CIELAB under D65
  std::array<Vec3, 256> lab;                           // equal-ΔE76 samples of the polyline
  std::array<std::array<std::uint8_t, 3>, 256> srgb8;  // display sRGB of each sample

  // t in [0, 1] (clamped; NaN gives entry 0).
  const std::array<std::uint8_t, 3>& at(double t) const;
};

// lagoon (blue–green–yellow), ember (black–purple–orange–cream), dusk (blue–grey–yellow, kind
// to colour-vision deficiencies), balance (blue–white–red, for differences).
const std::vector<Colormap>& builtinColormaps();
// Throws skin::Error naming the value and the known names.
const Colormap& findColormap(std::string_view name);

// The colormap through explicit CIELAB control points (at least two).
Colormap makeColormap(std::string name, std::string description, std::vector<Vec3> controlLab,
                      bool diverging = false);

}  // namespace skin
