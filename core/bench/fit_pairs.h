#pragma once
// Capture pairs the fit benches share: the synthetic subject's clean pair and the same with the
// camera noise the cascade's default training assumes.
#include <cstdint>

#include "core/nn/cascade.h"
#include "core/sim/capture.h"

namespace skin::bench {

// The shots with signal-dependent camera noise (σ² = a·μ + b, μ relative to the white) added to
// their linear values; deterministic for the seed.
CapturePair withCameraNoise(const CapturePair& clean, double whiteLevel, const NoiseModel& noise,
                            std::uint64_t seed = 11);

}  // namespace skin::bench
