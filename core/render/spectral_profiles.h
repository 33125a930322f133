#pragma once
// The part of a profile table that does not depend on the light (docs/rendering.md "Profile
// tables"): for every node of the table's grid and every wavelength of the model's grid, the
// energy of the radial profile R_λ(r) in each shell. A light only weights these over wavelength
// (channel c of shell k is Σ_λ w(c, λ) E_λ[k]), so a table under a new light, or six LEDs, costs
// a weighting and a fit per node instead of the transforms.
//
// The energy within radius b is a closed-form functional of the profile's Hankel transform:
// 2π ∫₀ᵇ R(r) r dr = ∫₀^∞ R̂(q) b J1(qb) dq. R̂ is smooth and decays with q, so it is sampled on a
// coarse grid (uniform up to 0.25 mm⁻¹, geometric above) and taken as piecewise linear between the
// samples; the oscillating kernel is integrated exactly over each piece (Filon's idea), which
// leaves only the interpolation error of R̂ — no Bessel function is sampled per node.
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/jobs/job.h"
#include "core/lut/lut.h"
#include "core/skin/skin_model.h"

namespace skin {

// The frequencies (mm⁻¹) of the coarse grid for a relative spacing s: steps of s × knee up to
// the knee, then a factor (1 + s) apart up to kMaxHankelFrequency.
inline constexpr double kHankelKnee = 0.25;         // mm⁻¹: a profile 3 mm wide stays exact
inline constexpr double kMaxHankelFrequency = 2e4;  // beyond every skin profile's decay to 1e-10
std::vector<double> hankelFrequencies(double spacing);

// W (edges × frequencies): the energy within radius edges[k] of a profile whose transform takes
// the values R̂_j at q_j (linear between them, 0 beyond the last) is Σ_j W(k, j) R̂_j.
std::vector<double> hankelShellKernel(std::span<const double> q, std::span<const double> edges);

// ∫ J0 over [a, b] divided by (b − a): Gauss–Legendre below x = 25, the asymptotic series of
// ∫ₓ^∞ J0 above (error < 1e-7 there). Exposed for tests.
double meanBesselJ0(double a, double b);

class SpectralProfiles {
 public:
  // Shell edges as ProfileTable's (edges[0] = 0, then inner … reach); spacing as
  // hankelFrequencies.
  static SpectralProfiles build(const SkinModel& model, const LutAxes& axes,
                                std::span<const double> edges, double spacing,
                                const JobContext& ctx = {});

  std::size_t nodes() const { return nodes_; }
  std::size_t wavelengths() const { return wavelengths_; }
  std::size_t shells() const { return shells_; }
  // Energy of node n at wavelength i in shell k (within the reach; shell 0 from r = 0).
  std::span<const double> energies(std::size_t node, std::size_t i) const {
    return {&energy_[(node * wavelengths_ + i) * shells_], shells_};
  }
  // The closed-form total diffuse reflectance R_λ of node n (what the transform at q = 0 is).
  std::span<const double> albedo(std::size_t node) const {
    return {&albedo_[node * wavelengths_], wavelengths_};
  }
  std::size_t frequencies() const { return frequencies_; }
  std::size_t transformsEvaluated() const { return transforms_; }
  double buildSeconds() const { return buildSeconds_; }

  // For the disk cache: the raw arrays and their restoration.
  const std::vector<double>& energyData() const { return energy_; }
  const std::vector<double>& albedoData() const { return albedo_; }
  static SpectralProfiles fromData(std::size_t nodes, std::size_t wavelengths, std::size_t shells,
                                   std::vector<double> energy, std::vector<double> albedo);

 private:
  std::size_t nodes_ = 0, wavelengths_ = 0, shells_ = 0, frequencies_ = 0, transforms_ = 0;
  std::vector<double> energy_;  // nodes × wavelengths × shells
  std::vector<double> albedo_;  // nodes × wavelengths
  double buildSeconds_ = 0;
};

}  // namespace skin
