#include "core/fit/isolation.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/jobs/job.h"
#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

ShotShift requireRegistered(int width, int height, const std::function<float(std::size_t)>& greenA,
                            const std::function<float(std::size_t)>& greenB, double maxShift) {
  ShotShift shift;
  // Phase correlation needs some extent to be meaningful; small crops are not checked.
  if (width < 64 || height < 64) return shift;
  // On a box-downsampled copy no larger than 1024 pixels a side, so that a shift of more than
  // maxShift pixels still shows (phase correlation is sub-pixel), and of its central window of
  // at most 512 × 512: a global shift shows in any part of the frame, and a 512² transform
  // costs a sixteenth of a 1024² one (which no longer fits the caches).
  const int factor = std::max(1, (std::max(width, height) + 1023) / 1024);
  const int w = std::min(512, width / factor), h = std::min(512, height / factor);
  const int x0 = (width / factor - w) / 2 * factor, y0 = (height / factor - h) / 2 * factor;
  cv::Mat ga(h, w, CV_32F), gb(h, w, CV_32F);
  parallelFor(static_cast<std::size_t>(h), [&](std::size_t yb, std::size_t ye) {
    for (int y = static_cast<int>(yb); y < static_cast<int>(ye); ++y)
      for (int x = 0; x < w; ++x) {
        double sa = 0, sb = 0;
        for (int dy = 0; dy < factor; ++dy)
          for (int dx = 0; dx < factor; ++dx) {
            const std::size_t p =
                static_cast<std::size_t>(y0 + y * factor + dy) * static_cast<std::size_t>(width) +
                static_cast<std::size_t>(x0 + x * factor + dx);
            const double va = greenA(p), vb = greenB(p);
            if (std::isfinite(va) && std::isfinite(vb)) {
              sa += va;
              sb += vb;
            }
          }
        ga.at<float>(y, x) = static_cast<float>(sa);
        gb.at<float>(y, x) = static_cast<float>(sb);
      }
  });
  double response = 0;
  const cv::Point2d measured = cv::phaseCorrelate(ga, gb, cv::noArray(), &response);
  shift.x = measured.x * factor;
  shift.y = measured.y * factor;
  if (std::hypot(shift.x, shift.y) > maxShift && response > 0.1)
    fail("the two shots are misregistered by (", shift.x, ", ", shift.y, ") pixels (more than ",
         maxShift, "): did the subject move between the shots?");
  return shift;
}

void requireBlueMixDelta(double delta) {
  requireFinite(delta, "blue-mix delta");
  if (!(delta > 0)) fail("blue-mix delta must be positive, got ", delta);
}

IsolationResult isolateBlue(const Image& a, const Image& b, double delta, double maxShift) {
  requireBlueMixDelta(delta);
  if (a.width != b.width || a.height != b.height)
    fail("the broadband shot is ", a.width, "x", a.height, " but the broadband+blue shot is ",
         b.width, "x", b.height);
  if (a.channels < 3 || b.channels < 3) fail("blue isolation needs RGB images");
  IsolationResult r;
  // Global registration check on the green channels (the shots are taken in quick succession).
  const ShotShift shift = requireRegistered(
      a.width, a.height, [&](std::size_t p) { return a.at(p, 1); },
      [&](std::size_t p) { return b.at(p, 1); }, maxShift);
  r.shiftX = shift.x;
  r.shiftY = shift.y;
  r.blue.width = a.width;  // the size of `a`, not a copy of its pixels or attributes
  r.blue.height = a.height;
  r.blue.channels = 3;
  r.blue.channelNames = {"R", "G", "B"};
  assignLarge(r.blue.pixels, a.pixelCount() * 3, 0.0f);
  std::atomic<std::size_t> clamped{0};
  parallelFor(a.pixelCount(), [&](std::size_t begin, std::size_t end) {
    std::size_t chunkClamped = 0;
    for (std::size_t p = begin; p < end; ++p)
      for (int c = 0; c < 3; ++c) {
        float v = isolatedValue(a.at(p, c), b.at(p, c), delta);
        if (v < 0) {
          v = 0;
          ++chunkClamped;
        }
        r.blue.pixels[p * 3 + static_cast<std::size_t>(c)] = v;
      }
    clamped += chunkClamped;
  });
  r.negativeClamped = clamped;
  return r;
}

}  // namespace skin
