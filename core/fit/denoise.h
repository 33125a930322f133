#pragma once
// The fit's spatially aware estimate for noisy captures: an edge-aware smoothing of the decoded
// shots before the per-pixel fit, whose range weights come from the camera's noise model. A
// neighbour counts by how far its colour is from the pixel's in units of the pixel's expected
// noise, so differences at the noise level are averaged away and detail that stands above it
// (freckles, moles, vein edges) is kept. Neighbouring skin shares its chromophores at the scale
// of the noise; per-pixel estimates would otherwise fit the noise (paper §6 trains its networks
// on noise for the same reason).
#include "core/jobs/job.h"
#include "core/maps/pixels.h"
#include "core/nn/cascade.h"

namespace skin {

struct SpatialOptions {
  bool enabled = false;
  int radius = 6;  // taps each side along rows, then columns; spatial σ = radius / 1.5 pixels
  // k: a neighbour whose colour differs from the pixel's by Σ z = d²/2σ² over the channels
  // weighs exp(−max(0, Σ z − channels) / 2k²): with k = 3, a 3σ difference in two of the six
  // channels about 0.7, in all six about 0.3.
  double rangeSigmas = 3.0;
  NoiseModel noise;  // σ² = a·μ + b relative to the white (default: the simulator's)
  static constexpr int kMaxRadius = 16;
  // Throws skin::Error naming the option (as the CLI spells it) and its value.
  void check() const;
};

// Smooths the fitted pixels of `shots` (one or two decoded shots of one scene, registered): the
// same weights for every shot, taken over all their channels, so that the blue isolation sees a
// consistent pair. Masked pixels neither change nor contribute. Deterministic for any thread
// count. Returns the number of smoothed pixels.
std::size_t smoothShots(DecodedImage& first, DecodedImage* second, const SpatialOptions& options,
                        const JobContext& ctx = {});

}  // namespace skin
