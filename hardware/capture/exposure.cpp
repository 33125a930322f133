#include "hardware/capture/exposure.h"

#include <algorithm>

#include "core/io/image_io.h"
#include "core/util/error.h"

namespace skin::capture {

namespace fs = std::filesystem;

nlohmann::json ExposureCheck::toJson() const {
  nlohmann::json j = {{"path", path}, {"clipped_fraction", clippedFraction}, {"p99", p99}};
  if (!problem.empty()) j["problem"] = problem;
  return j;
}

float percentile(std::vector<float>& values, double q) {
  if (values.empty()) fail("percentile of no values");
  if (!(q >= 0 && q <= 1)) fail("percentile: q = ", q, " is not in [0, 1]");
  const auto k = static_cast<std::size_t>(q * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

ExposureCheck checkExposure(const fs::path& file, const ExposureLimits& limits) {
  ExposureCheck x;
  x.path = file.string();
  Image image;
  try {
    image = readImage(file);
  } catch (const Error& e) {
    x.problem = concat("unreadable: ", e.what());
    return x;
  }
  const std::size_t n = image.pixelCount();
  if (n == 0) {
    x.problem = "empty image";
    return x;
  }
  std::vector<float> brightest(n);
  std::size_t clipped = 0;
  const int channels = std::min(image.channels, 3);
  for (std::size_t p = 0; p < n; ++p) {
    float m = 0;
    for (int c = 0; c < channels; ++c) m = std::max(m, image.at(p, c));
    brightest[p] = m;
    if (m >= 0.998f) ++clipped;
  }
  x.p99 = percentile(brightest, 0.99);
  x.clippedFraction = static_cast<double>(clipped) / static_cast<double>(n);
  if (x.clippedFraction > limits.maxClippedFraction)
    x.problem = concat("clipped: ", x.clippedFraction * 100, " % of pixels at full scale (limit ",
                       limits.maxClippedFraction * 100, " %)");
  else if (x.p99 < limits.minP99)
    x.problem = concat("underexposed: the 99th percentile is ", x.p99 * 100,
                       " % of full scale (limit ", limits.minP99 * 100, " %)");
  return x;
}

}  // namespace skin::capture
