#pragma once
// Blue isolation (paper §4.2, Eq. 1, with δ explicit; docs/calibration.md): the broadband shot A
// (broadband LEDs at weights w) and the mixed shot B (the same LEDs at δ·w plus the blue LED);
// in linear camera RGB the response to the blue LED alone is B − δ·A.
#include <functional>
#include <string>

#include "core/io/image_io.h"

namespace skin {

struct IsolationResult {
  Image blue;                       // synthesised blue-LED response, linear camera RGB
  std::size_t negativeClamped = 0;  // channel values below zero set to 0
  double shiftX = 0, shiftY = 0;    // measured global misregistration (pixels)
};

// Eq. 1 for one channel value: B − δ·A, as float (negative results are the caller's to clamp).
inline float isolatedValue(float broadband, float blueMix, double delta) {
  return static_cast<float>(blueMix - delta * broadband);
}

// δ must be finite and positive; throws skin::Error otherwise.
void requireBlueMixDelta(double delta);

// The global shift (pixels) between two shots of width × height, from the green values that
// greenA(p) and greenB(p) give for pixel p: phase correlation of a box-downsampled central
// window. Throws skin::Error if it exceeds maxShift pixels; shots under 64 × 64 are not checked
// (shift 0). The values must be finite or are skipped.
struct ShotShift {
  double x = 0, y = 0;
};
ShotShift requireRegistered(int width, int height, const std::function<float(std::size_t)>& greenA,
                            const std::function<float(std::size_t)>& greenB, double maxShift = 1.0);

// Both images are linear (decode first). Throws skin::Error if the sizes differ or the global
// shift between the two shots exceeds maxShift pixels (phase correlation of the green channels,
// checked on images of at least 64 × 64 pixels).
IsolationResult isolateBlue(const Image& broadband, const Image& blueMix, double delta,
                            double maxShift = 1.0);

}  // namespace skin
