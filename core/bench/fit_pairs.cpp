#include "core/bench/fit_pairs.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace skin::bench {

CapturePair withCameraNoise(const CapturePair& clean, double whiteLevel, const NoiseModel& n,
                            std::uint64_t seed) {
  CapturePair out = clean;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  for (Image* im : {&out.broadband, &out.blueMix})
    for (float& v : im->pixels) {
      const double mu = std::max(0.0, static_cast<double>(v)) / whiteLevel;
      v = static_cast<float>(v + whiteLevel * std::sqrt(n.a * mu + n.b) * g(rng));
    }
  return out;
}

}  // namespace skin::bench
