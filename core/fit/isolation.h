#pragma once
// Blue isolation (paper §4.2, Eq. 1, with δ explicit, numerics.md §0.2): the broadband shot A
// (broadband LEDs at weights w) and the mixed shot B (the same LEDs at δ·w plus the blue LED);
// in linear camera RGB the response to the blue LED alone is B − δ·A.
#include <string>

#include "core/io/image_io.h"

namespace skin {

struct IsolationResult {
  Image blue;                       // synthesised blue-LED response, linear camera RGB
  std::size_t negativeClamped = 0;  // channel values below zero set to 0
  double shiftX = 0, shiftY = 0;    // measured global misregistration (pixels)
};

// Both images are linear (decode first). Throws skin::Error if the sizes differ or the global
// shift between the two shots exceeds maxShift pixels (phase correlation of the green channels,
// checked on images of at least 64 × 64 pixels).
IsolationResult isolateBlue(const Image& broadband, const Image& blueMix, double delta,
                            double maxShift = 1.0);

}  // namespace skin
