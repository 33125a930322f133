#include "core/fit/denoise.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

void SpatialOptions::check() const {
  if (!enabled) return;
  if (radius < 1 || radius > kMaxRadius)
    fail("fit option spatial-radius = ", radius, ": expected 1 to ", kMaxRadius);
  if (!(rangeSigmas > 0 && std::isfinite(rangeSigmas)))
    fail("fit option spatial-sigmas = ", rangeSigmas, ": expected a positive number");
  if (!(noise.a >= 0 && noise.b > 0 && std::isfinite(noise.a) && std::isfinite(noise.b)))
    fail("fit option noise = ", noise.a, ",", noise.b, ": expected a >= 0 and b > 0");
}

namespace {

// exp(−t) for t in [0, kRange) by linear interpolation in a table (the filter evaluates one per
// neighbour and pixel); 0 beyond, where the weight is below 2e-7.
class NegExpTable {
 public:
  static constexpr double kRange = 16;
  static constexpr int kSize = 4096;
  NegExpTable() {
    for (int i = 0; i <= kSize; ++i)
      table_[static_cast<std::size_t>(i)] = std::exp(-kRange * i / kSize);
  }
  double operator()(double t) const {
    if (!(t < kRange)) return 0;
    const double u = t * (kSize / kRange);
    const auto i = static_cast<std::size_t>(u);
    const double f = u - static_cast<double>(i);
    return table_[i] + f * (table_[i + 1] - table_[i]);
  }

 private:
  std::array<double, kSize + 1> table_{};
};

}  // namespace

namespace {

// The shots' channels per pixel (3 or 6) and the usable mask.
struct Planes {
  int w = 0, h = 0, channels = 3;
  std::vector<float> values;  // pixel-major, `channels` per pixel
  std::vector<std::uint8_t> usable;
};

// One pass along rows or columns of the noise-weighted filter: each usable pixel becomes the
// weighted mean of the usable pixels within `radius` along the line.
Planes smoothAlong(const Planes& in, bool alongRows, const SpatialOptions& o,
                   const NegExpTable& negExp, const JobContext& ctx) {
  Planes out = in;
  const int lines = alongRows ? in.h : in.w, length = alongRows ? in.w : in.h;
  const double spatialSigma = o.radius / 1.5;
  const double spatialScale = 1 / (2 * spatialSigma * spatialSigma);
  const double rangeScale = 1 / (2 * o.rangeSigmas * o.rangeSigmas);
  const int channels = in.channels;
  parallelFor(
      static_cast<std::size_t>(lines),
      [&](std::size_t lineBegin, std::size_t lineEnd) {
        for (std::size_t line = lineBegin; line < lineEnd; ++line)
          for (int i = 0; i < length; ++i) {
            auto pixel = [&](int at) {
              return alongRows
                         ? line * static_cast<std::size_t>(in.w) + static_cast<std::size_t>(at)
                         : static_cast<std::size_t>(at) * static_cast<std::size_t>(in.w) + line;
            };
            const std::size_t p = pixel(i);
            if (!in.usable[p]) continue;
            // A neighbour's difference per channel in the shot's noise variance at the pixel:
            // the difference of two noisy samples of one colour has twice it, so z = d² / 2σp²
            // is 1 on average; only what the channels' z exceed that by lowers the weight.
            const float* centre = &in.values[p * static_cast<std::size_t>(channels)];
            double variance[6], sum[6] = {0, 0, 0, 0, 0, 0};
            for (int c = 0; c < channels; ++c)
              variance[c] = o.noise.a * std::max(0.0, double{centre[c]}) + o.noise.b;
            double total = 0;
            const int from = std::max(0, i - o.radius), to = std::min(length - 1, i + o.radius);
            for (int j = from; j <= to; ++j) {
              const std::size_t q = pixel(j);
              if (!in.usable[q]) continue;
              const float* v = &in.values[q * static_cast<std::size_t>(channels)];
              double z = 0;
              for (int c = 0; c < channels; ++c) {
                const double d = double{v[c]} - centre[c];
                z += d * d / (2 * variance[c]);
              }
              const double weight = negExp((j - i) * (j - i) * spatialScale +
                                           std::max(0.0, z - channels) * rangeScale);
              if (weight == 0) continue;
              total += weight;
              for (int c = 0; c < channels; ++c) sum[c] += weight * v[c];
            }
            // total >= 1: the pixel itself counts fully.
            for (int c = 0; c < channels; ++c)
              out.values[p * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)] =
                  static_cast<float>(sum[c] / total);
          }
      },
      ctx);
  return out;
}

}  // namespace

std::size_t smoothShots(DecodedImage& first, DecodedImage* second, const SpatialOptions& o,
                        const JobContext& ctx) {
  o.check();
  if (!o.enabled) return 0;
  const int w = first.width, h = first.height;
  if (second && (second->width != w || second->height != h))
    fail("spatial smoothing: the shots are ", w, "x", h, " and ", second->width, "x",
         second->height);
  Planes planes;
  planes.w = w;
  planes.h = h;
  planes.channels = second ? 6 : 3;
  const std::size_t n = first.rgb.size(), channels = static_cast<std::size_t>(planes.channels);
  resizeLarge(planes.values, n * channels);
  planes.usable.resize(n);
  std::size_t smoothed = 0;
  for (std::size_t p = 0; p < n; ++p) {
    planes.usable[p] = first.mask[p] && (!second || second->mask[p]);
    smoothed += planes.usable[p];
    for (std::size_t c = 0; c < channels; ++c)
      planes.values[p * channels + c] = static_cast<float>(
          c < 3 ? first.rgb[p][static_cast<int>(c)] : second->rgb[p][static_cast<int>(c - 3)]);
  }
  // Rows, then columns: two passes of 2r + 1 taps instead of one of (2r + 1)², the separable
  // approximation of a bilateral filter (Pham & van Vliet, ICME 2005). The second pass measures
  // differences against the shot's noise too, not the smaller noise the first pass left: that
  // is more permissive, and on the bench's noisy pair it removed more of the noise (fit.frontier,
  // docs/accuracy.md).
  const NegExpTable negExp;
  const Planes result =
      smoothAlong(smoothAlong(planes, true, o, negExp, ctx), false, o, negExp, ctx);
  for (std::size_t p = 0; p < n; ++p) {
    if (!result.usable[p]) continue;
    for (std::size_t c = 0; c < channels; ++c) {
      const double v = result.values[p * channels + c];
      if (c < 3)
        first.rgb[p][static_cast<int>(c)] = v;
      else
        second->rgb[p][static_cast<int>(c - 3)] = v;
    }
  }
  return smoothed;
}

}  // namespace skin
