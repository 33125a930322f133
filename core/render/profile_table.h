#pragma once
// Radial scattering profiles for rendering (paper §7.1): for each parameter vector of a 4D grid,
// the two-layer profile R(r) weighted to linear RGB under one light, stored as the fraction of
// its energy in each of a set of concentric shells (its shape; the renderer scales it to the
// texel's albedo), and as a fitted sum of Gaussians (a fixed set of widths, non-negative
// weights) for fast separable convolution. Interpolated multilinearly in (∛Cm, βm, ∛Ch, Che).
#include <Eigen/Core>
#include <array>
#include <span>
#include <string>
#include <vector>

#include "core/jobs/job.h"
#include "core/lut/lut.h"
#include "core/skin/skin_model.h"

namespace skin {

class SpectralProfiles;

// How the shells' energies are integrated (docs/rendering.md "Profile tables"):
//   hankel    — per node and wavelength, the profile's Hankel transform on a coarse grid of
//               frequencies, integrated over each shell in closed form; light-independent, so
//               a light only weights it (the default);
//   reference — per node and light, the weighted profile in r by a qSamples-step Hankel
//               quadrature at every shell edge and middle, Simpson's rule in ln r.
enum class ProfileMethod { Hankel, Reference };

// Where profileTableFor may look before it computes (the bench turns both off to time a table
// from nothing). Not part of what a table's values depend on.
struct ProfileCaching {
  bool memory = true;  // this process's recent tables and spectral profiles
  bool disk = true;    // profileCacheDirectory(): tables per light, spectral profiles per model
};

struct ProfileTableOptions {
  std::array<int, 4> bins = {8, 2, 8, 2};  // grid nodes along ∛Cm, βm, ∛Ch, Che
  int shells = 40;                         // geometric shells from innerMm to reachMm
  double innerMm = 0.005, reachMm = 8.0;
  ProfileMethod method = ProfileMethod::Hankel;
  // hankel: the relative spacing of the frequency samples (uniform below 1 mm⁻¹, geometric
  // above; bench render.profile-table measures it).
  double hankelSpacing = 0.05;
  int qSamples = 4096;  // reference: Hankel quadrature (docs/model.md "Profile quadrature")
  // The Gaussian widths (mm) of the fitted form, shared by every node so that a render blurs
  // each width once: from sub-texel to the red light's diffusion reach, a factor 1.8 apart (an
  // even ladder: bench render.profile-table measures the fit's misplaced energy by ladder).
  std::vector<double> gaussianSigmasMm = {0.005, 0.009, 0.0162, 0.0292, 0.0525, 0.0945,
                                          0.17,  0.306, 0.551,  0.992,  1.79,   3.21};
  ProfileCaching caching;

  // Throws skin::Error naming the field and its value: bins within 1..64, shells within 4..400,
  // 0 < inner < reach, qSamples within the model's quadrature range, at least one Gaussian width,
  // every width positive, hankelSpacing within (0, 0.5].
  void check() const;
  // Everything the table's values depend on besides the model and the light, for cache keys.
  std::string key() const;
};

class ProfileTable {
 public:
  // `weights` (3 × grid wavelengths): channel c of a reflectance R is Σ_λ w(c, λ) R_λ (the
  // renderer uses CIE XYZ under the light: never negative, so every shape is a positive kernel;
  // negative weights would give shapes with negative lobes, which the fit cannot follow).
  static ProfileTable build(const SkinModel& model,
                            const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                            const ProfileTableOptions& options = {}, const JobContext& ctx = {});
  // The same from light-independent spectral profiles built on this table's grid and shells
  // (SpectralProfiles::build with shellEdges(options) and LutAxes::uniform(config, bins)).
  static ProfileTable fromSpectral(const SpectralProfiles& spectral, const SkinModel& model,
                                   const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                   const ProfileTableOptions& options);
  // The shell edges of `options`: 0, then `shells` geometric steps from innerMm to reachMm.
  static std::vector<double> shellEdges(const ProfileTableOptions& options);
  // One node at `p` (options.bins ignored): every lookup returns its profile — the homogeneous
  // method's single profile, without the grid.
  static ProfileTable buildAt(const SkinModel& model,
                              const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                              const SkinParameters& p, const ProfileTableOptions& options = {},
                              const JobContext& ctx = {});

  const ProfileTableOptions& options() const { return options_; }
  std::size_t nodes() const { return axes_.entries(); }
  int shells() const { return options_.shells; }
  // Shell k spans [edges()[k], edges()[k + 1]) mm; shell 0 starts at 0.
  const std::vector<double>& edges() const { return edges_; }
  int gaussians() const { return static_cast<int>(options_.gaussianSigmasMm.size()); }

  // Interpolated shell fractions for channel-major output: out[c · shells + k], each channel
  // summing to 1.
  void shape(const SkinParameters& p, std::span<float> out) const;
  // Interpolated Gaussian weights: out[c · gaussians + j], each channel summing to 1.
  void gaussianWeights(const SkinParameters& p, std::span<float> out) const;
  // Fraction of a channel's energy within radius r for interpolated fractions `channelShape`
  // (linear in r² within a shell: a constant density).
  double energyWithin(std::span<const float> channelShape, double rMm) const;
  // Mean density (per mm²) of shell k for a channel with fractions `channelShape`.
  double shellDensity(std::span<const float> channelShape, int k) const;
  int shellOf(double rMm) const;  // -1 beyond the reach

  // Diagnostics per node and channel: the profile's integrated energy within the reach, the
  // closed-form albedo, and the Gaussian fit's misplaced energy (½ Σ |shape − fit|, 0..1).
  struct NodeStats {
    std::array<double, 3> integrated{}, albedo{}, fitError{};
  };
  const std::vector<NodeStats>& stats() const { return stats_; }
  SkinParameters parametersAt(std::size_t node) const;
  double maxFitError() const;
  double meanFitError() const;
  double buildSeconds() const { return buildSeconds_; }
  // For the disk cache: the stored arrays and their restoration (sizes checked).
  const std::vector<float>& shapeData() const { return shapes_; }
  const std::vector<float>& gaussianData() const { return gaussians_; }
  static ProfileTable fromData(const SkinModel& model, const ProfileTableOptions& options,
                               std::vector<float> shapes, std::vector<float> gaussians,
                               std::vector<NodeStats> stats);

 private:
  static ProfileTable buildOn(const SkinModel& model, LutAxes axes,
                              const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                              const ProfileTableOptions& options, const JobContext& ctx);
  static ProfileTable weighted(const SpectralProfiles& spectral, LutAxes axes,
                               const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                               const ProfileTableOptions& options);
  void buildReference(const SkinModel& model, const Eigen::MatrixXd& weights,
                      const JobContext& ctx);
  void allocate();
  // Stores channel c of a node from its shell energies: the shape, the fitted Gaussians and
  // their misplaced energy.
  void storeNode(std::size_t node, int c, const Eigen::VectorXd& energy, double albedo,
                 const Eigen::MatrixXd& basis);
  Eigen::MatrixXd gaussianBasis() const;
  void interpolate(const SkinParameters& p, const std::vector<float>& data, std::size_t stride,
                   std::span<float> out) const;
  ProfileTableOptions options_;
  LutAxes axes_;
  std::vector<double> edges_;
  std::vector<float> shapes_;     // nodes × 3 × shells
  std::vector<float> gaussians_;  // nodes × 3 × gaussians
  std::vector<NodeStats> stats_;
  double buildSeconds_ = 0;
};

// The fraction of a 2D Gaussian's energy (standard deviation sigma per axis) in the annulus
// [a, b).
double gaussianShellEnergy(double sigmaMm, double aMm, double bMm);

}  // namespace skin
