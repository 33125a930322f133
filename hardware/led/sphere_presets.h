#pragma once
// The sphere's two capture lights as LED weights, from the rig profile (paper §4.1): the D65
// metamer, and the same scaled by the blue-mix δ plus the blue LED (Eq. 1's second shot).
#include <map>
#include <string>

#include "core/rig/rig_profile.h"

namespace skin::led {

inline constexpr int kPresetD65Metamer = 1;
inline constexpr int kPresetD65MetamerBlue = 2;

struct SpherePresets {
  std::map<std::string, double> d65m, d65mBlue;  // weights in [0, 1]: 1 is full duty
};

// The metamer's weights are scaled together so that the brightest channel of either preset runs
// at `headroom` of full duty; `blue` is the blue LED's weight in the second preset before that
// scaling.
SpherePresets spherePresets(const RigProfile& rig, double blue = 1.0, double headroom = 0.9);

// "d65m" | "d65m-blue" → preset number; throws skin::Error naming the value otherwise.
int presetNumber(const std::string& name);

}  // namespace skin::led
