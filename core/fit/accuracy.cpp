#include "core/fit/accuracy.h"

#include <cmath>
#include <cstddef>
#include <string>

#include "core/maps/maps_ops.h"

namespace skin {

MapBundle syntheticFitSubject(int w) {
  MapBundle m = MapBundle::create(w, w);
  const double s = 256.0 / w;
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t p =
          static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      const double a = 0.5 + 0.45 * std::sin(0.05 * s * x + 0.03 * s * y),
                   b = 0.5 + 0.45 * std::cos(0.04 * s * y - 0.02 * s * x);
      const double u = std::cbrt(0.002) + a * (std::cbrt(0.3) - std::cbrt(0.002));
      const double v = std::cbrt(0.003) + b * (std::cbrt(0.25) - std::cbrt(0.003));
      m.channel("Cm")[p] = static_cast<float>(u * u * u);
      m.channel("betam")[p] = static_cast<float>(0.5 + 0.4 * std::sin(0.02 * s * (x + y)));
      m.channel("Ch")[p] = static_cast<float>(v * v * v);
      m.channel("Che")[p] = static_cast<float>(0.3 + 0.25 * std::cos(0.03 * s * (x - y)));
      m.channel("Che_total")[p] = m.channel("Che")[p] * m.channel("Ch")[p];
      m.channel("mask")[p] = 1;
    }
  return m;
}

nlohmann::json parameterErrors(const MapBundle& fit, const MapBundle& truth) {
  nlohmann::json out;
  for (const char* ch : {"Cm", "betam", "Ch", "Che"}) {
    double s = 0;
    const auto &a = fit.channel(ch), &b = truth.channel(ch);
    for (std::size_t p = 0; p < a.size(); ++p) s += std::abs(a[p] - b[p]);
    out[std::string(ch) + "_mae"] = s / static_cast<double>(a.size());
  }
  return out;
}

nlohmann::json reconstructionError(const SkinModel& model, const MapBundle& fit,
                                   const MapBundle& truth, const Spectrum& light) {
  const CompareStats s =
      compareImages(reconstructAlbedo(model, fit, light), InputEncoding::Linear,
                    reconstructAlbedo(model, truth, light), InputEncoding::Linear);
  return {{"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

}  // namespace skin
