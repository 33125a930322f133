#include "core/color/cct.h"

#include <algorithm>
#include <cmath>

#include "core/util/error.h"

namespace skin {
namespace {

constexpr double kC2 = 1.4388e-2;  // m·K

struct Uv {
  double u, v;
};

Uv uvOf(const Vec3& xyz) {
  const double d = xyz[0] + 15.0 * xyz[1] + 3.0 * xyz[2];
  return {4.0 * xyz[0] / d, 6.0 * xyz[1] / d};
}

Uv planckUv(double kelvin, const Observer& obs) {
  Vec3 sum = Vec3::Zero();
  for (std::size_t i = 0; i < obs.grid.size(); ++i) {
    const double p = planckRadiance(obs.grid.at(i), kelvin);
    sum += p * Vec3(obs.x[i], obs.y[i], obs.z[i]);
  }
  return uvOf(sum);
}

double distance2(Uv a, Uv b) {
  return (a.u - b.u) * (a.u - b.u) + (a.v - b.v) * (a.v - b.v);
}

}  // namespace

double planckRadiance(double wavelengthNm, double kelvin) {
  const double lambda = wavelengthNm * 1e-9;
  // Relative: the c1 factor cancels in chromaticity; scaled to keep values near 1.
  return 1e-30 / (std::pow(lambda, 5.0) * std::expm1(kC2 / (lambda * kelvin)));
}

namespace {

// Coarse scan in log T over 1000-100000 K, then golden-section on the bracket around the best
// sample.
constexpr int kScanSteps = 400;
const double kScanLo = std::log(1000.0), kScanHi = std::log(100000.0);

double scanLogKelvin(int i) {
  return kScanLo + (kScanHi - kScanLo) * i / kScanSteps;
}

}  // namespace

PlanckianLocus::PlanckianLocus(const Observer& observer) : observer_(observer) {
  for (int i = 0; i <= kScanSteps; ++i) {
    const Uv p = planckUv(std::exp(scanLogKelvin(i)), observer_);
    scanU_.push_back(p.u);
    scanV_.push_back(p.v);
  }
}

CctResult PlanckianLocus::cct(const Vec3& xyz) const {
  requireFinite(xyz, "emitter XYZ");
  if (!(xyz[1] > 0) || xyz.minCoeff() < 0)
    fail("CCT needs an emitter with positive luminance and non-negative XYZ");
  const Uv target = uvOf(xyz);
  int best = 0;
  double bestD = INFINITY;
  for (int i = 0; i <= kScanSteps; ++i) {
    const double d = distance2(
        Uv{scanU_[static_cast<std::size_t>(i)], scanV_[static_cast<std::size_t>(i)]}, target);
    if (d < bestD) {
      bestD = d;
      best = i;
    }
  }
  double a = scanLogKelvin(std::max(0, best - 1));
  double b = scanLogKelvin(std::min(kScanSteps, best + 1));
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = distance2(planckUv(std::exp(c), observer_), target);
  double fd = distance2(planckUv(std::exp(d), observer_), target);
  for (int it = 0; it < 80; ++it) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = distance2(planckUv(std::exp(c), observer_), target);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = distance2(planckUv(std::exp(d), observer_), target);
    }
  }
  const double t = std::exp(0.5 * (a + b));
  const Uv p = planckUv(t, observer_);
  double duv = std::sqrt(distance2(p, target));
  if (target.v < p.v) duv = -duv;
  return {t, duv, target.u, target.v};
}

CctResult PlanckianLocus::cctOfEmitter(const Spectrum& emitter) const {
  return cct(emitterXyz(observer_, emitter));
}

CctResult cctFromXyz(const Vec3& xyz, const Observer& observer) {
  return PlanckianLocus(observer).cct(xyz);
}

CctResult cctOfEmitter(const Spectrum& emitter, const Observer& observer) {
  return PlanckianLocus(observer).cctOfEmitter(emitter);
}

}  // namespace skin
