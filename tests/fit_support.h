#pragma once
// A small LED-sphere LUT (48 × 10 × 48 × 4) the fitting tests share: built once per test process.
#include "core/lut/lut.h"

namespace skin::test {

inline const Lut& smallLedLut() {
  static const Lut lut = [] {
    LutBuildOptions o;
    o.bins = {48, 10, 48, 4};
    return buildLut(SkinModel{}, makeLutCondition("led-sphere", RigProfile{}, WavelengthGrid{}), o);
  }();
  return lut;
}

}  // namespace skin::test
