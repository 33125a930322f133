#include "hardware/led/sphere_presets.h"

#include <algorithm>

#include "core/util/error.h"

namespace skin::led {

SpherePresets spherePresets(const RigProfile& rig, double blue, double headroom) {
  if (!(blue >= 0)) fail("blue LED weight must be ≥ 0, got ", blue);
  if (!(headroom > 0 && headroom <= 1)) fail("headroom must be in (0, 1], got ", headroom);
  SpherePresets p;
  p.d65m = rig.broadbandWeights();
  p.d65mBlue = p.d65m;
  for (auto& [name, w] : p.d65mBlue) w *= rig.blueMixDelta;
  p.d65mBlue["Blue"] += blue;
  double peak = 0;
  for (const auto* preset : {&p.d65m, &p.d65mBlue})
    for (const auto& [name, w] : *preset) peak = std::max(peak, w);
  if (!(peak > 0)) fail("the rig profile's broadband light has no LED weight above zero");
  for (auto* preset : {&p.d65m, &p.d65mBlue})
    for (auto& [name, w] : *preset) w *= headroom / peak;
  return p;
}

int presetNumber(const std::string& name) {
  if (name == "d65m") return kPresetD65Metamer;
  if (name == "d65m-blue") return kPresetD65MetamerBlue;
  fail("preset '", name, "': expected d65m, d65m-blue or off");
}

}  // namespace skin::led
