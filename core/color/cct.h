#pragma once
// Correlated colour temperature and Duv of an emitter: the nearest point of the Planckian locus
// in the CIE 1960 uv diagram (c2 = 1.4388e-2 m·K), found by a log-spaced scan over
// 1000-100000 K and a golden-section refinement. Duv is the signed distance, positive above the
// locus (greener), as in ANSI C78.377.
#include <vector>

#include "core/color/colorimetry.h"

namespace skin {

struct CctResult {
  double cctKelvin = 0;
  double duv = 0;
  double u = 0, v = 0;  // CIE 1960 of the emitter
};

// The locus sampled once for an observer, for callers that need many CCTs (a bisection on a
// blend's CCT): the scan's 401 locus points are then computed once instead of per call.
class PlanckianLocus {
 public:
  explicit PlanckianLocus(const Observer& observer);
  CctResult cct(const Vec3& xyz) const;
  CctResult cctOfEmitter(const Spectrum& emitter) const;

 private:
  Observer observer_;
  std::vector<double> scanU_, scanV_;  // the locus at the scan's temperatures
};

CctResult cctFromXyz(const Vec3& xyz, const Observer& observer);
CctResult cctOfEmitter(const Spectrum& emitter, const Observer& observer);
// Planck's law, relative spectral radiance at wavelength nm and temperature K.
double planckRadiance(double wavelengthNm, double kelvin);

}  // namespace skin
