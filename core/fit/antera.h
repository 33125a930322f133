#pragma once
// Import of a Miravex Antera 3D export (paper §5.1): albedo, pigmentation (melanin) and redness
// (haemoglobin) maps, optional height map. Cm and Ch are fitted on the albedo with the 2D LUT
// under the Antera illuminant; the pigmentation and redness maps are scaled linearly to the mean
// and variance of the fitted Cm and Ch; then βm and Che are searched in the 4D LUT with Cm and Ch
// fixed ("augmented"). "albedo-only" fits all four on the albedo instead, for comparison.
#include <optional>
#include <string>

#include "core/fit/fit.h"
#include "core/nn/cascade.h"

namespace skin {

// A scalar map stored as an image: grayscale (first channel, 0-1 → [min, max]) or false colour
// inverted through a colormap ("jet", or a CSV file `index,r,g,b` with values 0-1, first row
// the colour of `min`, last of `max`), nearest colour in RGB.
struct ScalarMapSpec {
  std::string path;
  std::string colormap = "gray";
  double min = 0, max = 1;
  // Throws skin::Error naming the map and the bad value: no file, a non-finite bound, or a
  // range without max > min. readScalarMap checks.
  void check() const;
};
std::vector<float> readScalarMap(const ScalarMapSpec& spec, int* width = nullptr,
                                 int* height = nullptr);

// An OBJ mesh's vertex heights (z) rasterised onto a width × height grid spanning the mesh's x-y
// bounding box (y up): the mean z per pixel, empty pixels filled from the nearest covered one.
std::vector<float> rasteriseObjHeight(const std::filesystem::path& path, int width, int height);

enum class AnteraMode { Augmented, AlbedoOnly };
AnteraMode parseAnteraMode(std::string_view);  // "augmented" | "albedo-only"
std::string_view anteraModeName(AnteraMode);

struct AnteraInputs {
  std::string albedo;
  ScalarMapSpec pigmentation, redness;
  std::optional<std::string> height;  // a height-map image or an OBJ mesh (× heightScale → mm)
  double heightScale = 1.0;
  double pitchMm = 0.1;  // 56 × 56 mm at 0.1 mm
  InputEncoding albedoEncoding = InputEncoding::Srgb;
  // Throws skin::Error naming the field and its value: a missing albedo, pigmentation or redness
  // file, a bad map range (ScalarMapSpec::check), a pixel pitch that is not a positive finite
  // length, a height scale that is not finite. importAntera checks.
  void check() const;
};

// "--dir D": the first files whose names contain albedo / pigment / redness / height (any case).
AnteraInputs findAnteraFiles(const std::filesystem::path& dir);

struct LinearRemap {
  double scale = 1, offset = 0;
  double fittedMean = 0, fittedStd = 0, mapMean = 0, mapStd = 0;
};

struct AnteraResult {
  MapBundle maps;
  LinearRemap cm, ch;  // pigmentation → Cm, redness → Ch
  FitStats stats;
};

// `network` (augmented mode): an antera cascade (paper §6) estimates βm and Che from the albedo's
// CIELAB with the remapped Cm and Ch given, instead of the search among the LUT's bins.
AnteraResult importAntera(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                          const AnteraInputs& in, AnteraMode mode, const JobContext& ctx = {},
                          const NnCascade* network = nullptr);

// Antera-style region statistics over a rectangle (masked-in pixels only).
struct RegionStats {
  std::size_t pixels = 0;
  double mean = 0, stddev = 0, relativeVariation = 0, min = 0, max = 0;  // variation = stddev
};
RegionStats regionStats(const MapBundle& maps, const std::string& channel, int x, int y, int w,
                        int h);

}  // namespace skin
