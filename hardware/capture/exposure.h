#pragma once
// The exposure check made on every captured image (clipping, underexposure; the limits are the
// preset's), and the percentile it is built on, which the Capture workspace also uses to scale
// frames for the screen.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hardware/capture/capture_preset.h"

namespace skin::capture {

struct ExposureCheck {
  std::string path;  // relative to the session folder
  double clippedFraction = 0, p99 = 0;
  std::string problem;  // empty: within the preset's limits
  nlohmann::json toJson() const;
};

// The value of rank ⌊q·(n − 1)⌋ (the lower nearest rank); reorders `values`. Throws on an empty
// list or q outside [0, 1].
float percentile(std::vector<float>& values, double q);

// Clipping: a pixel whose brightest channel is at full scale (≥ 0.998); underexposure: the 99th
// percentile of the brightest channel below the limit.
ExposureCheck checkExposure(const std::filesystem::path& file, const ExposureLimits& limits);

}  // namespace skin::capture
