#pragma once
// An X-Rite ColorChecker Classic (24 patches, 6 × 4) in a photograph: found by OpenCV's mcc
// detector or placed by four points, then sampled patch by patch (docs/calibration.md).
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/color/conversions.h"
#include "core/io/image_io.h"

namespace skin {

struct ChartPatch {
  int index = 0;      // 1..24 in the standard order (1 dark skin ... 19 white ... 24 black)
  Vec3 rgb{0, 0, 0};  // trimmed mean of the patch's inner area, in the image's own values
  Vec3 stddev{0, 0, 0};
  std::size_t pixels = 0;  // pixels averaged
  bool saturated = false;  // some inner pixel reached the saturation level
};

struct ChartSample {
  std::vector<ChartPatch> patches;  // 24
  std::array<double, 8> corners{};  // centres of patches 1, 6, 24, 19 (x, y pairs)
  std::string method;               // "mcc", "corners" or "csv"
  nlohmann::json toJson() const;    // {"patches": [...], "corners": [...], ...}
  std::string toCsv() const;        // index,r,g,b,sd_r,sd_g,sd_b,pixels,saturated
  std::vector<Vec3> rgb() const;    // the 24 means
  std::size_t saturatedCount() const;
};

struct ChartOptions {
  double innerFraction = 0.5;    // side of the sampled square, as a fraction of the patch pitch
  double trimFraction = 0.1;     // dropped from each end per channel before averaging
  double saturationLevel = 1.0;  // a value at or above 0.999 × this marks the patch saturated
  // Throws skin::Error naming the field and its value: an inner fraction outside (0, 0.9], a
  // trim outside [0, 0.5), a saturation level that is not positive. Sampling checks.
  void check() const;
};

// "x1,y1,x2,y2,x3,y3,x4,y4": the centres of patches 1 (dark skin), 6 (bluish green), 24 (black)
// and 19 (white), in pixels with pixel centres at integer coordinates (OpenCV's convention).
// Throws naming the text when there are not 8 numbers or the points do not go round the chart.
std::array<double, 8> parseChartCorners(std::string_view text);

// Samples the 24 patches from four patch centres (the manual fallback).
ChartSample sampleChart(const Image& image, const std::array<double, 8>& corners,
                        const ChartOptions& options = {}, const std::string& source = "image");

// Finds the chart with OpenCV mcc and samples it; the orientation is checked on the neutral row
// (white to black), so a chart upside down is read in the right order. Throws skin::Error naming
// `source` when no chart is found.
ChartSample detectChart(const Image& image, const ChartOptions& options = {},
                        const std::string& source = "image");

// Patches from a CSV written by ChartSample::toCsv (or any CSV with index,r,g,b columns first,
// 24 rows; the ninth column, when present, is the saturated flag). Throws naming file and line.
ChartSample readChartCsv(const std::filesystem::path& path);

}  // namespace skin
