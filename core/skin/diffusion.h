#pragma once
// Diffusion approximations for a homogeneous turbid layer (units: mm, mm⁻¹). The dipole for a
// semi-infinite half-space (Jensen et al. 2001) and the multipole for a slab (Donner & Jensen
// 2005), with closed-form totals, radial profiles and their Hankel transforms
// (docs/model.md §3).
#include <cstddef>
#include <string>

namespace skin {

// Diffuse Fresnel reflectance Fdr(η) (Egan & Hilgeman fits, both branches), η = n_inside /
// n_outside. Index-matched faces (|η - 1| < 1e-6) return exactly 0: the fits give ≈0.0017 there.
// The fits hold on [kFresnelFitEtaMin, kFresnelFitEtaMax]; any other η throws skin::Error.
double fresnelDiffuseReflectance(double eta);
// Boundary term A = (1 + Fdr) / (1 - Fdr); exactly 1 for index-matched faces.
double boundaryA(double eta);

// Where the Fdr fits hold: A stays within 2 % of the exact cosine-weighted hemispherical Fresnel
// mean (the 2 % points are η = 0.445 and 2.33, rounded inwards; docs/model.md §3). Outside, the
// fits drift and then diverge: Fdr = 1 at η = 3.848 and η = 0.260, beyond which A < 0 and R < 0.
inline constexpr double kFresnelFitEtaMin = 0.45;
inline constexpr double kFresnelFitEtaMax = 2.3;
// Throws skin::Error "<what> = η is outside [0.45, 2.3] where the diffuse-Fresnel fit holds"
// unless η is finite and inside that range; `what` names the key or option.
void requireFresnelFitRange(double eta, const std::string& what);

struct Medium {
  double sigmaA = 0;       // absorption, mm⁻¹ (≥ 0)
  double sigmaSPrime = 0;  // reduced scattering, mm⁻¹ (> 0)
  double sigmaTPrime() const { return sigmaA + sigmaSPrime; }
  double albedo() const { return sigmaSPrime / sigmaTPrime(); }     // α'
  double sigmaTr() const;                                           // √(3 σa σt')
  double diffusion() const { return 1.0 / (3.0 * sigmaTPrime()); }  // D
  double meanFreePath() const { return 1.0 / sigmaTPrime(); }       // ℓ
};
// Throws skin::Error naming the value unless σa ≥ 0 and σs' > 0 are finite.
void validateMedium(const Medium& m);

// The largest explicit pair count (Fixed, and configuration or --poles): the explicit sum equals
// the closed form to 1e-15 from a few thousand pairs on (docs/model.md §3), 20 000 is the
// reference count of `bench --filter model.poles`, and every pair costs four exponentials per
// wavelength and slab, so 2e9 pairs would hang `model spectrum`.
inline constexpr int kMaxPolePairs = 20000;

// How many image-source pairs i = -n..n the multipole uses.
enum class PoleMode {
  Infinite,  // the whole series: the totals are geometric in the pair index, so closed form
  Adaptive,  // explicit sum until the first omitted pair is damped below `tolerance`
  Fixed,     // explicit sum of `pairs` pairs (DJ05 and the public code use 5-10), ≤ kMaxPolePairs
};

struct PoleOptions {
  PoleMode mode = PoleMode::Infinite;
  int pairs = 10;           // Fixed
  double tolerance = 1e-7;  // Adaptive
  // Adaptive: a sum that would need more pairs (σa → 0) throws skin::Error instead of returning
  // a truncated series; the closed form (Infinite) holds there.
  int maxPairs = 200000;
  // Throws skin::Error naming the field and its value: Fixed, pairs outside [0, kMaxPolePairs];
  // otherwise a tolerance outside (0, 1). The slab functions check.
  void check() const;
};

// How the slab was evaluated, for the hard cases the user should know about.
struct SlabDiagnostics {
  int pairs = 0;                 // n of i = -n..n
  bool thinSlabClamped = false;  // ℓ ≥ d: the real source was moved to d/2 (patwonder guard a)
  bool noAbsorptionLimit = false;  // σa = 0: the exact linear-fluence limit was used
};

struct SlabTotals {
  double R = 0, T = 0;
};

// Plane-integrated reflectance and transmittance of a slab of thickness d lit through the face
// whose boundary term is aEntry (the other face has aExit). Infinite mode sums the series in
// closed form; Fixed with a large count converges to it (tested).
SlabTotals multipoleTotals(const Medium& m, double thickness, double aEntry, double aExit,
                           const PoleOptions& poles = {}, SlabDiagnostics* diag = nullptr);
// The same totals by explicit summation over the pairs of `poles` (Fixed or Adaptive), the
// reference the closed form is tested against.
SlabTotals multipoleTotalsBySummation(const Medium& m, double thickness, double aEntry,
                                      double aExit, const PoleOptions& poles,
                                      SlabDiagnostics* diag = nullptr);
// Semi-infinite dipole total diffuse reflectance R_d.
double dipoleTotal(const Medium& m, double a);

// Radial profiles in mm⁻² (fraction of the entering power per unit area at distance r mm).
double dipoleProfile(const Medium& m, double a, double r);
SlabTotals multipoleProfile(const Medium& m, double thickness, double aEntry, double aExit,
                            double r, const PoleOptions& poles = {});

// The Bessel function J0 by rational approximations (Hart et al., Computer Approximations, 1968,
// in the form of Numerical Recipes' bessj0): |error| < 1e-7 for every x, an order of magnitude
// faster than std::cyl_bessel_j, which dominated the profile transforms (docs/model.md).
double besselJ0(double x);

// Hankel transforms f̂(q) = 2π ∫ f(r) J0(qr) r dr of the profiles (f̂(0) is the total): the
// totals with σtr replaced by √(σtr² + q²).
double dipoleHankel(const Medium& m, double a, double q);
SlabTotals multipoleHankel(const Medium& m, double thickness, double aEntry, double aExit, double q,
                           const PoleOptions& poles = {});

}  // namespace skin
