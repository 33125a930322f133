#pragma once
// The four-parameter spectral skin model of Gitlina et al. 2020 §3 (after Jimenez et al. 2010 and
// Donner & Jensen 2006): an epidermis slab (multipole) over a semi-infinite dermis (dipole),
// combined per wavelength; parameters melanin fraction Cm, eumelanin blend βm, dermal
// haemoglobin fraction Ch and epidermal haemoglobin Che as a fraction of Ch.
#include <Eigen/Core>
#include <span>
#include <vector>

#include "core/skin/diffusion.h"
#include "core/skin/model_config.h"
#include "core/spectral/spectrum.h"

namespace skin {

struct SkinParameters {
  double cm = 0.0135, betam = 0.5, ch = 0.07, che = 0.25;
  double cheAbsolute() const { return che * ch; }  // what maps show as "total" Che
};

enum class RangePolicy { Reject, Clamp };

// Per-wavelength layer coefficients (mm⁻¹) for one parameter set.
struct LayerCoefficients {
  std::vector<double> sigmaAEpidermis, sigmaSEpidermis, sigmaADermis, sigmaSDermis;
};

// Counts of the hard cases met while evaluating (docs/model.md "Numerical hard cases").
// (An adaptive pole sum that would exceed its cap throws instead of being counted.)
struct ModelDiagnostics {
  int thinSlabClamps = 0;
  int maxPolePairs = 0;
};

// Slab totals of the epidermis for light entering from above (↓) and from the dermis (↑).
struct EpidermisTotals {
  double rDown = 0, tDown = 0, rUp = 0, tUp = 0;
};

class SkinModel {
 public:
  explicit SkinModel(SkinModelConfig config = {}, WavelengthGrid grid = {});

  const SkinModelConfig& config() const { return config_; }
  const WavelengthGrid& grid() const { return grid_; }

  // Chromophore spectra on the grid (mm⁻¹): pure eumelanin, pheomelanin, baseline tissue,
  // whole blood at the configured oxygenation, and the epidermal reduced scattering.
  const std::vector<double>& eumelanin() const { return eumelanin_; }
  const std::vector<double>& pheomelanin() const { return pheomelanin_; }
  const std::vector<double>& baseline() const { return baseline_; }
  const std::vector<double>& blood() const { return blood_; }
  const std::vector<double>& oxyBlood() const { return oxy_; }
  const std::vector<double>& deoxyBlood() const { return deoxy_; }
  const std::vector<double>& epidermalScattering() const { return scatterEpi_; }

  // Reject: throws skin::Error naming the parameter and its range. Clamp: into the range.
  // NaN or infinite values always throw.
  SkinParameters checkParameters(const SkinParameters& p, RangePolicy policy) const;

  LayerCoefficients layers(const SkinParameters& p) const;
  double epidermisAbsorption(const SkinParameters& p, std::size_t i) const;
  double dermisAbsorption(double ch, std::size_t i) const;

  // Exact evaluation (multipole with adaptive poles at every wavelength). Parameters are used
  // as given (check them first); results are in [0, 1].
  void reflectance(const SkinParameters& p, std::span<double> out,
                   ModelDiagnostics* diag = nullptr) const;
  std::vector<double> reflectance(const SkinParameters& p, ModelDiagnostics* diag = nullptr) const;

  EpidermisTotals epidermisTotals(double sigmaA, std::size_t i,
                                  ModelDiagnostics* diag = nullptr) const;
  double dermisTotal(double sigmaA, std::size_t i) const;
  // The layer combination of the configuration, and the optional entrance Fresnel factor.
  double combine(const EpidermisTotals& e, double r2) const;

  // Radial diffuse reflectance profile R(r) (mm⁻²) at grid wavelength i, through the Hankel-domain
  // product of the layers' transforms; qSamples trapezoid steps up to qMax (0: automatic).
  struct ProfileQuadrature {
    int qSamples = 8192;
    double qMax = 0;
  };
  // Bounds of a profile request. Each radius costs qSamples Bessel evaluations per row of weights,
  // and 2^19 steps are 64 times the default. Skin profiles fall below 1e-6 mm⁻² within 50 mm
  // (tested); beyond a metre q·r would only feed J0 arguments that overflow (r = 1e308).
  static constexpr int kMinProfileQSamples = 16;
  static constexpr int kMaxProfileQSamples = 1 << 19;
  static constexpr double kMaxProfileRadiusMm = 1000.0;
  std::vector<double> profile(const SkinParameters& p, std::size_t i, std::span<const double> rMm,
                              const ProfileQuadrature& quad) const;
  std::vector<double> profile(const SkinParameters& p, std::size_t i,
                              std::span<const double> rMm) const {
    return profile(p, i, rMm, ProfileQuadrature{});
  }
  // Profiles weighted over wavelength: out[c][k] = Σ_λ weights(c, λ) R_λ(r_k), e.g. linear RGB
  // profiles with colorimetric weights. The spectral sum is taken in the Hankel domain, so the
  // cost is one inverse transform per row of weights, not per wavelength.
  std::vector<std::vector<double>> weightedProfile(const SkinParameters& p,
                                                   const Eigen::MatrixXd& weights,
                                                   std::span<const double> rMm,
                                                   const ProfileQuadrature& quad) const;

  // The Hankel transform R̂(q) = 2π ∫ R(r) J0(qr) r dr of the whole radial profile at grid
  // wavelength i (the top slab's own reflection plus what comes back from below; R̂(0) is the
  // total diffuse reflectance) at ascending frequencies q (mm⁻¹). Stops once |R̂| has stayed
  // below `tail` × R̂(0) for three frequencies (the transforms decay like e^(−q·depth)) and
  // returns how many entries it filled; the rest are 0. out.size() must equal q.size().
  std::size_t profileTransform(const SkinParameters& p, std::size_t i, std::span<const double> q,
                               std::span<double> out, double tail = 1e-10) const;

  double entranceTransmittance() const;

 private:
  // G(q): the part of the transform beyond the top slab's own reflection (written to *top when
  // given), combined per frequency as the layers' totals are (never in r).
  double belowTransform(const Medium& epi, const Medium& derm, double q, double* top) const;
  PoleOptions poles() const;
  SkinModelConfig config_;
  WavelengthGrid grid_;
  std::vector<double> eumelanin_, pheomelanin_, baseline_, oxy_, deoxy_, blood_, scatterEpi_;
  double aTop_, aInterfaceDown_, aInterfaceUp_, aDermis_;
};

// Fast evaluation for LUTs: per wavelength, the epidermis totals tabulated against σa_epi on a
// log grid spanning the parameter box (the slab's scattering and thickness do not depend on the
// parameters), interpolated linearly in log σa; the dermis dipole is exact.
class TabulatedSkinModel {
 public:
  explicit TabulatedSkinModel(const SkinModel& model, int samplesPerWavelength = 2048);
  void reflectance(const SkinParameters& p, std::span<double> out) const;
  std::vector<double> reflectance(const SkinParameters& p) const;
  // For LUT builds that hold Ch fixed over many entries: the dermis totals per wavelength.
  std::vector<double> dermisTotals(double ch) const;
  void reflectanceWithDermis(const SkinParameters& p, std::span<const double> dermis,
                             std::span<double> out) const;
  const SkinModel& model() const { return model_; }
  int samples() const { return samples_; }

 private:
  EpidermisTotals lookup(double sigmaA, std::size_t i) const;
  const SkinModel& model_;
  int samples_;
  std::vector<double> logMin_, logStep_;
  std::vector<EpidermisTotals> table_;  // [wavelength][sample]
};

}  // namespace skin
