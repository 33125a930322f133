#include "core/fit/isolation.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/util/error.h"

namespace skin {

IsolationResult isolateBlue(const Image& a, const Image& b, double delta, double maxShift) {
  requireFinite(delta, "blue-mix delta");
  if (!(delta > 0)) fail("blue-mix delta must be positive, got ", delta);
  if (a.width != b.width || a.height != b.height)
    fail("the broadband shot is ", a.width, "x", a.height, " but the broadband+blue shot is ",
         b.width, "x", b.height);
  if (a.channels < 3 || b.channels < 3) fail("blue isolation needs RGB images");
  IsolationResult r;
  // Global registration check on the green channels (the shots are taken in quick succession).
  // Phase correlation needs some extent to be meaningful; small crops are not checked.
  if (a.width >= 64 && a.height >= 64) {
    cv::Mat ga(a.height, a.width, CV_64F), gb(b.height, b.width, CV_64F);
    for (int y = 0; y < a.height; ++y)
      for (int x = 0; x < a.width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(a.width) +
                              static_cast<std::size_t>(x);
        const double va = a.at(p, 1), vb = b.at(p, 1);
        const bool ok = std::isfinite(va) && std::isfinite(vb);
        ga.at<double>(y, x) = ok ? va : 0.0;
        gb.at<double>(y, x) = ok ? vb : 0.0;
      }
    double response = 0;
    const cv::Point2d shift = cv::phaseCorrelate(ga, gb, cv::noArray(), &response);
    r.shiftX = shift.x;
    r.shiftY = shift.y;
    if (std::hypot(shift.x, shift.y) > maxShift && response > 0.1)
      fail("the two shots are misregistered by (", shift.x, ", ", shift.y, ") pixels (more than ",
           maxShift, "): did the subject move between the shots?");
  }
  r.blue = a;
  r.blue.channels = 3;
  r.blue.channelNames = {"R", "G", "B"};
  r.blue.attributes.clear();
  r.blue.pixels.assign(a.pixelCount() * 3, 0.0f);
  for (std::size_t p = 0; p < a.pixelCount(); ++p)
    for (int c = 0; c < 3; ++c) {
      float v = static_cast<float>(b.at(p, c) - delta * a.at(p, c));
      if (v < 0) {
        v = 0;
        ++r.negativeClamped;
      }
      r.blue.pixels[p * 3 + static_cast<std::size_t>(c)] = v;
    }
  return r;
}

}  // namespace skin
