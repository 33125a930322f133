#pragma once
// The exact diffuse Fresnel reflectance the tests hold the model's polynomial fit against.
#include <cmath>
#include <numbers>

namespace skin::test {

// Fdr by definition: the cosine-weighted hemispherical mean of the unpolarised Fresnel
// reflectance for light inside a medium of relative index η (midpoint rule, 20 000 nodes).
inline double exactDiffuseFresnel(double eta) {
  constexpr int kNodes = 20000;
  constexpr double kHalfPi = std::numbers::pi / 2;
  double sum = 0;
  for (int k = 0; k < kNodes; ++k) {
    const double theta = (k + 0.5) * kHalfPi / kNodes;
    const double ci = std::cos(theta), si = std::sin(theta), st = eta * si;
    double f = 1.0;  // total internal reflection
    if (st < 1.0) {
      const double ct = std::sqrt(1.0 - st * st);
      const double rs = (eta * ci - ct) / (eta * ci + ct), rp = (eta * ct - ci) / (eta * ct + ci);
      f = 0.5 * (rs * rs + rp * rp);
    }
    sum += 2.0 * si * ci * f;
  }
  return sum * kHalfPi / kNodes;
}

}  // namespace skin::test
