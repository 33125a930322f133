#include "core/skin/diffusion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/util/error.h"

namespace skin {
void PoleOptions::check() const {
  if (mode == PoleMode::Fixed) {
    if (pairs < 0 || pairs > kMaxPolePairs)
      fail("pole pair count ", pairs, " is outside [0, ", kMaxPolePairs, "]");
  } else if (!(tolerance > 0 && tolerance < 1)) {
    fail("adaptive pole tolerance ", tolerance, " must lie in (0, 1)");
  }
}

namespace {

constexpr double kPi = std::numbers::pi;

bool indexMatched(double eta) {
  return std::abs(eta - 1.0) < 1e-6;
}

// Flux through the plane from a point source at signed height z (Fick's law, the dipole R_E term).
double poleKernel(double z, double sigmaTr, double r) {
  const double rho2 = r * r + z * z;
  const double rho = std::sqrt(rho2);
  return z * (1.0 + sigmaTr * rho) * std::exp(-sigmaTr * rho) / (4.0 * kPi * rho2 * rho);
}

// Transform of poleKernel: ½ sgn(z) e^(-|z| p).
double poleHankel(double z, double p) {
  if (z == 0.0) return 0.0;
  return 0.5 * std::copysign(std::exp(-std::abs(z) * p), z);
}

struct Poles {
  double ell, zb0, zbd, period;
  int pairs;
};

Poles placePoles(const Medium& m, double d, double aEntry, double aExit, const PoleOptions& opt,
                 double decay, SlabDiagnostics* diag) {
  validateMedium(m);
  requireFinite(d, "slab thickness");
  if (!(d > 0)) fail("slab thickness must be positive, got ", d, " mm");
  const double D = m.diffusion();
  Poles p{m.meanFreePath(), 2.0 * aEntry * D, 2.0 * aExit * D, 0, 0};
  if (p.ell >= d) {
    // The real source would lie outside the slab and R or T turn negative (docs/model.md §4).
    p.ell = 0.5 * d;
    if (diag) diag->thinSlabClamped = true;
  }
  p.period = 2.0 * (d + p.zb0 + p.zbd);
  opt.check();
  if (opt.mode == PoleMode::Fixed) {
    p.pairs = opt.pairs;
  } else {
    // The first omitted pair is damped by e^(-σtr·P·n); the tail beyond it is smaller still.
    const double needed = std::ceil(std::log(1.0 / opt.tolerance) / (decay * p.period));
    if (!(needed <= opt.maxPairs)) {
      if (opt.mode == PoleMode::Adaptive)
        fail("adaptive pole sum at sigma_a = ", m.sigmaA, " mm^-1 needs ", needed,
             " pairs, above its cap of ", opt.maxPairs,
             ": a truncated sum would be wrong; use poles \"infinite\" (the closed form)");
      // Profiles and their transforms have no closed form in the pair index.
      fail("multipole profile at sigma_a = ", m.sigmaA, " mm^-1 needs ", needed,
           " pole pairs, above the cap of ", opt.maxPairs, ": the absorption is too weak");
    }
    p.pairs = std::max(static_cast<int>(needed), 1);
  }
  if (diag) diag->pairs = p.pairs;
  return p;
}

// Σ over pole pairs of f(z_r,i) - f(z_v,i) for R and of f(d - z_r,i) - f(d - z_v,i) for T.
template <class F>
SlabTotals sumPoles(const Poles& p, double d, F&& f) {
  SlabTotals out;
  // Sum from the outermost pairs inwards: the small terms first keeps the digits.
  for (int k = p.pairs; k >= 0; --k) {
    for (int i : {k, -k}) {
      const double zr = i * p.period + p.ell;
      const double zv = i * p.period - p.ell - 2.0 * p.zb0;
      out.R += f(zr) - f(zv);
      out.T += f(d - zr) - f(d - zv);
      if (k == 0) break;
    }
  }
  return out;
}

}  // namespace

void requireFresnelFitRange(double eta, const std::string& what) {
  requireFinite(eta, what.c_str());
  if (!(eta >= kFresnelFitEtaMin && eta <= kFresnelFitEtaMax))
    fail(what, " = ", eta, " is outside [", kFresnelFitEtaMin, ", ", kFresnelFitEtaMax,
         "] where the diffuse-Fresnel fit holds");
}

// Egan & Hilgeman, Optical Properties of Inhomogeneous Materials (Academic Press, 1979), as
// Jensen et al. 2001 Eq. 5 prints the η ≥ 1 branch; valid range: kFresnelFitEtaMin/Max.
double fresnelDiffuseReflectance(double eta) {
  requireFinite(eta, "relative index of refraction");
  if (!(eta > 0)) fail("relative index of refraction must be positive, got ", eta);
  requireFresnelFitRange(eta, "relative index of refraction");
  if (indexMatched(eta)) return 0.0;
  if (eta >= 1.0) return -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
  return -0.4399 + 0.7099 / eta - 0.3319 / (eta * eta) + 0.0636 / (eta * eta * eta);
}

double boundaryA(double eta) {
  if (indexMatched(eta)) return 1.0;
  const double f = fresnelDiffuseReflectance(eta);
  return (1.0 + f) / (1.0 - f);
}

double Medium::sigmaTr() const {
  return std::sqrt(3.0 * sigmaA * sigmaTPrime());
}

void validateMedium(const Medium& m) {
  requireFinite(m.sigmaA, "absorption coefficient");
  requireFinite(m.sigmaSPrime, "reduced scattering coefficient");
  if (m.sigmaA < 0) fail("absorption coefficient must not be negative, got ", m.sigmaA, " mm^-1");
  if (!(m.sigmaSPrime > 0))
    fail("reduced scattering coefficient must be positive, got ", m.sigmaSPrime, " mm^-1");
}

SlabTotals multipoleTotalsBySummation(const Medium& m, double d, double aEntry, double aExit,
                                      const PoleOptions& opt, SlabDiagnostics* diag) {
  const double sigmaTr = std::sqrt(3.0 * std::max(0.0, m.sigmaA) * std::max(0.0, m.sigmaTPrime()));
  PoleOptions explicitOpt = opt;
  if (explicitOpt.mode == PoleMode::Infinite) explicitOpt.mode = PoleMode::Adaptive;
  // σa = 0 needs no pole count (and any finite count would give R = 1, T = 0).
  if (m.sigmaA == 0.0) explicitOpt = {PoleMode::Fixed, 0, 0, 0};
  const Poles p = placePoles(m, d, aEntry, aExit, explicitOpt, sigmaTr, diag);
  const double alpha = m.albedo();
  if (m.sigmaA == 0.0) {
    // No absorption: the fluence between the extrapolated boundaries is piecewise linear and the
    // flux splits by distance; the pole series would need infinitely many terms.
    if (diag) diag->noAbsorptionLimit = true;
    const double span = d + p.zb0 + p.zbd;
    return {alpha * (d + p.zbd - p.ell) / span, alpha * (p.ell + p.zb0) / span};
  }
  SlabTotals s = sumPoles(p, d, [&](double z) { return poleHankel(z, sigmaTr); });
  return {alpha * s.R, alpha * s.T};
}

namespace {

// The whole pole series in closed form for a decay rate `sigma`: σtr for the totals, and
// √(σtr² + q²) for their Hankel transforms (docs/model.md §2).
SlabTotals closedFormTotals(const Medium& m, double d, double aEntry, double aExit, double sigma,
                            SlabDiagnostics* diag) {
  const Poles p = placePoles(m, d, aEntry, aExit, {PoleMode::Fixed, 0, 0, 0}, sigma, diag);
  const double alpha = m.albedo();
  const double span = d + p.zb0 + p.zbd;
  const double a = p.ell, b = p.ell + 2.0 * p.zb0, P = p.period;
  // With 0 < a < d and b < P every pole keeps its sign as i grows, so each of the four image
  // families is e^(-σ·offset) · Σ q^k with q = e^(-σP) (docs/model.md §2): all exponents stay
  // negative, and 1 - q is taken with expm1 so that small σ keeps its digits.
  if (sigma * P == 0.0) {
    if (diag) diag->noAbsorptionLimit = true;
    return {alpha * (d + p.zbd - a) / span, alpha * (a + p.zb0) / span};
  }
  const double series = 1.0 / -std::expm1(-sigma * P);
  // e^(-σx) - e^(-σy) = e^(-σx)·(1 - e^(-σ(y - x))) for y ≥ x, the bracket by expm1: as σ → 0
  // both terms tend to 1 and their plain difference would lose every digit. The smaller argument
  // leads, so no exponent is positive (b > P - b when z_b0 is large).
  auto diff = [&](double x, double y) {
    if (y < x) return std::exp(-sigma * y) * std::expm1(-sigma * (x - y));
    return -std::exp(-sigma * x) * std::expm1(-sigma * (y - x));
  };
  const double R = (diff(a, P - a) + diff(b, P - b)) * series;
  const double T = (diff(d - a, d + b) + diff(P - d - b, P - d + a)) * series;
  if (diag) diag->pairs = -1;
  return {0.5 * alpha * R, 0.5 * alpha * T};
}

}  // namespace

SlabTotals multipoleTotals(const Medium& m, double d, double aEntry, double aExit,
                           const PoleOptions& opt, SlabDiagnostics* diag) {
  if (opt.mode != PoleMode::Infinite)
    return multipoleTotalsBySummation(m, d, aEntry, aExit, opt, diag);
  validateMedium(m);
  return closedFormTotals(m, d, aEntry, aExit, m.sigmaTr(), diag);
}

double dipoleTotal(const Medium& m, double a) {
  validateMedium(m);
  const double alpha = m.albedo();
  const double s = std::sqrt(3.0 * (1.0 - alpha));
  return 0.5 * alpha * (1.0 + std::exp(-4.0 / 3.0 * a * s)) * std::exp(-s);
}

double dipoleProfile(const Medium& m, double a, double r) {
  validateMedium(m);
  const double ell = m.meanFreePath(), zb = 2.0 * a * m.diffusion(), tr = m.sigmaTr();
  return m.albedo() * (poleKernel(ell, tr, r) + poleKernel(ell + 2.0 * zb, tr, r));
}

double dipoleHankel(const Medium& m, double a, double q) {
  validateMedium(m);
  const double ell = m.meanFreePath(), zb = 2.0 * a * m.diffusion(), tr = m.sigmaTr();
  const double p = std::sqrt(tr * tr + q * q);
  return 0.5 * m.albedo() * (std::exp(-p * ell) + std::exp(-p * (ell + 2.0 * zb)));
}

SlabTotals multipoleProfile(const Medium& m, double d, double aEntry, double aExit, double r,
                            const PoleOptions& opt) {
  const double tr = m.sigmaTr();
  const Poles p = placePoles(m, d, aEntry, aExit, opt, tr, nullptr);
  SlabTotals s = sumPoles(p, d, [&](double z) { return poleKernel(z, tr, r); });
  return {m.albedo() * s.R, m.albedo() * s.T};
}

SlabTotals multipoleHankel(const Medium& m, double d, double aEntry, double aExit, double q,
                           const PoleOptions& opt) {
  const double tr = m.sigmaTr();
  const double pq = std::sqrt(tr * tr + q * q);
  if (opt.mode == PoleMode::Infinite) {
    validateMedium(m);
    return closedFormTotals(m, d, aEntry, aExit, pq, nullptr);
  }
  // Higher frequencies decay faster, so the pole count for q = 0 is enough.
  const Poles p = placePoles(m, d, aEntry, aExit, opt, tr, nullptr);
  SlabTotals s = sumPoles(p, d, [&](double z) { return poleHankel(z, pq); });
  return {m.albedo() * s.R, m.albedo() * s.T};
}

double besselJ0(double x) {
  const double ax = std::abs(x);
  if (ax < 8.0) {
    const double y = x * x;
    const double num =
        57568490574.0 +
        y * (-13362590354.0 +
             y * (651619640.7 + y * (-11214424.18 + y * (77392.33017 + y * (-184.9052456)))));
    const double den =
        57568490411.0 +
        y * (1029532985.0 + y * (9494680.718 + y * (59272.64853 + y * (267.8532712 + y))));
    return num / den;
  }
  // Large arguments: the asymptotic amplitude and phase, each a short series in (8/x)².
  const double z = 8.0 / ax, y = z * z, phase = ax - 0.785398163397448;
  const double p = 1.0 + y * (-0.1098628627e-2 +
                              y * (0.2734510407e-4 + y * (-0.2073370639e-5 + y * 0.2093887211e-6)));
  const double q =
      -0.1562499995e-1 +
      y * (0.1430488765e-3 + y * (-0.6911147651e-5 + y * (0.7621095161e-6 - y * 0.934935152e-7)));
  return std::sqrt(0.636619772367581 / ax) * (std::cos(phase) * p - z * std::sin(phase) * q);
}

}  // namespace skin
