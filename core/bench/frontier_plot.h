#pragma once
// The fit.frontier results drawn as the trade-off users choose from: W27 ΔE00 median against
// seconds, both on log axes, one panel per input noise, Pareto-optimal settings filled and
// labelled (docs/accuracy.md shows it).
#include <nlohmann/json.hpp>

#include "core/io/image_io.h"

namespace skin::bench {

// `bench` is the JSON `skinstudio bench --json` prints (its `cases` and `machine`); throws
// skin::Error naming what is missing when it holds no fit.frontier result. A linear RGB image.
Image plotFrontier(const nlohmann::json& bench, int width = 1400, int height = 640);

}  // namespace skin::bench
