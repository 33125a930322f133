#include "core/skin/skin_model.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/jobs/job.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin {
namespace {

std::vector<double> powerLaw(const WavelengthGrid& g, double k, double e) {
  std::vector<double> out(g.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = k * std::pow(g.at(i), e);
  return out;
}

// Prahl's molar extinction (cm⁻¹/M) → whole-blood absorption in mm⁻¹ (docs/model.md §2).
std::vector<double> bloodAbsorption(const char* name, const WavelengthGrid& g,
                                    const SkinModelConfig& c) {
  const Spectrum eps = resampleColumn(loadBuiltin(name), 0, g);
  std::vector<double> out(g.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = std::numbers::ln10 * eps.values[i] * c.hemoglobinGramsPerLitre /
             c.hemoglobinMolarMass / 10.0;
  return out;
}

// Finite constants can still overflow on the grid (λ^300): name the keys of the formula.
void requireSpectrum(const std::vector<double>& s, const WavelengthGrid& g, const char* formula,
                     bool positive) {
  for (std::size_t i = 0; i < s.size(); ++i)
    if (!std::isfinite(s[i]) || (positive && !(s[i] > 0)))
      fail("model configuration: ", formula, " = ", s[i], " at ", g.at(i), " nm (must be finite",
           positive ? " and positive)" : ")");
}

double checkOne(double v, const ParameterRange& r, const char* name, RangePolicy policy) {
  requireFinite(v, name);
  if (v >= r.min && v <= r.max) return v;
  if (policy == RangePolicy::Clamp) return std::clamp(v, r.min, r.max);
  fail("parameter ", name, " = ", v, " is outside the model range [", r.min, ", ", r.max, "]");
}

}  // namespace

SkinModel::SkinModel(SkinModelConfig config, WavelengthGrid grid) : config_(config), grid_(grid) {
  config_.validate();
  grid_.validate();
  const auto& c = config_;
  eumelanin_ = powerLaw(grid_, c.eumelaninK, c.eumelaninExponent);
  pheomelanin_ = powerLaw(grid_, c.pheomelaninK, c.pheomelaninExponent);
  baseline_.resize(grid_.size());
  scatterEpi_.resize(grid_.size());
  for (std::size_t i = 0; i < grid_.size(); ++i) {
    const double l = grid_.at(i);
    baseline_[i] = c.baselineA + c.baselineB * std::exp(-(l - c.baselineC) / c.baselineW);
    scatterEpi_[i] = c.scatterMieA * std::pow(l, c.scatterMieExponent) +
                     c.scatterRayleigh * std::pow(l, c.scatterRayleighExponent);
  }
  oxy_ = bloodAbsorption("hb-oxy", grid_, c);
  deoxy_ = bloodAbsorption("hb-deoxy", grid_, c);
  blood_.resize(grid_.size());
  for (std::size_t i = 0; i < grid_.size(); ++i)
    blood_[i] = c.oxygenation * oxy_[i] + (1.0 - c.oxygenation) * deoxy_[i];
  requireSpectrum(eumelanin_, grid_, "melanin.eumelanin_K * lambda^melanin.eumelanin_exponent",
                  false);
  requireSpectrum(pheomelanin_, grid_,
                  "melanin.pheomelanin_K * lambda^melanin.pheomelanin_exponent", false);
  requireSpectrum(baseline_, grid_,
                  "baseline.a + baseline.b * exp(-(lambda - baseline.c_nm) / baseline.width_nm)",
                  true);
  requireSpectrum(blood_, grid_,
                  "blood absorption from hemoglobin.grams_per_litre / hemoglobin.molar_mass",
                  false);
  requireSpectrum(scatterEpi_, grid_,
                  "scattering.mie_a * lambda^scattering.mie_exponent + scattering.rayleigh * "
                  "lambda^scattering.rayleigh_exponent",
                  true);
  std::vector<double> dermis(grid_.size());
  for (std::size_t i = 0; i < grid_.size(); ++i) dermis[i] = c.dermisScattering * scatterEpi_[i];
  requireSpectrum(dermis, grid_, "scattering.dermis_factor * the epidermal scattering", true);
  // Boundary terms: η is the index of the layer over that of the medium across the face.
  aTop_ = boundaryA(c.etaEpidermis / c.etaOutside);
  aInterfaceDown_ = boundaryA(c.etaEpidermis / c.etaDermis);
  aInterfaceUp_ = aInterfaceDown_;
  aDermis_ = boundaryA(c.etaDermis / c.etaEpidermis);
}

PoleOptions SkinModel::poles() const {
  PoleOptions p;
  p.mode = config_.poleMode;
  p.pairs = config_.polePairs;
  p.tolerance = config_.poleTolerance;
  return p;
}

SkinParameters SkinModel::checkParameters(const SkinParameters& p, RangePolicy policy) const {
  return {checkOne(p.cm, config_.cm, "Cm", policy),
          checkOne(p.betam, config_.betam, "betam", policy),
          checkOne(p.ch, config_.ch, "Ch", policy), checkOne(p.che, config_.che, "Che", policy)};
}

double SkinModel::epidermisAbsorption(const SkinParameters& p, std::size_t i) const {
  const double cheAbs = p.che * p.ch;
  return p.cm * (p.betam * eumelanin_[i] + (1.0 - p.betam) * pheomelanin_[i]) + cheAbs * blood_[i] +
         (1.0 - p.cm - cheAbs) * baseline_[i];
}

double SkinModel::dermisAbsorption(double ch, std::size_t i) const {
  return ch * blood_[i] + (1.0 - ch) * baseline_[i];
}

LayerCoefficients SkinModel::layers(const SkinParameters& p) const {
  LayerCoefficients out;
  for (std::size_t i = 0; i < grid_.size(); ++i) {
    out.sigmaAEpidermis.push_back(epidermisAbsorption(p, i));
    out.sigmaSEpidermis.push_back(scatterEpi_[i]);
    out.sigmaADermis.push_back(dermisAbsorption(p.ch, i));
    out.sigmaSDermis.push_back(config_.dermisScattering * scatterEpi_[i]);
  }
  return out;
}

EpidermisTotals SkinModel::epidermisTotals(double sigmaA, std::size_t i,
                                           ModelDiagnostics* diag) const {
  const Medium epi{sigmaA, scatterEpi_[i]};
  const double d = config_.epidermisThicknessMm;
  SlabDiagnostics down, up;
  const SlabTotals sd = multipoleTotals(epi, d, aTop_, aInterfaceDown_, poles(), &down);
  const SlabTotals su = multipoleTotals(epi, d, aInterfaceUp_, aTop_, poles(), &up);
  if (diag) {
    diag->thinSlabClamps += down.thinSlabClamped + up.thinSlabClamped;
    diag->maxPolePairs = std::max({diag->maxPolePairs, down.pairs, up.pairs});
  }
  return {sd.R, sd.T, su.R, su.T};
}

double SkinModel::dermisTotal(double sigmaA, std::size_t i) const {
  return dipoleTotal({sigmaA, config_.dermisScattering * scatterEpi_[i]}, aDermis_);
}

double SkinModel::entranceTransmittance() const {
  const double n = config_.etaEpidermis / config_.etaOutside;
  const double f0 = (n - 1.0) * (n - 1.0) / ((n + 1.0) * (n + 1.0));
  return 1.0 - f0;
}

double SkinModel::combine(const EpidermisTotals& e, double r2) const {
  // Adding formula for the totals (the q = 0 term of the Hankel-domain product, §5.2).
  double r = config_.combination == LayerCombination::Directional
                 ? e.rDown + e.tDown * e.tUp * r2 / (1.0 - e.rUp * r2)
                 : e.rDown + e.tDown * e.tDown * r2 / (1.0 - e.rDown * r2);
  if (config_.entranceFresnel) r *= entranceTransmittance();
  return r;
}

void SkinModel::reflectance(const SkinParameters& p, std::span<double> out,
                            ModelDiagnostics* diag) const {
  if (out.size() != grid_.size())
    fail("reflectance buffer has ", out.size(), " samples, grid has ", grid_.size());
  for (std::size_t i = 0; i < grid_.size(); ++i)
    out[i] = combine(epidermisTotals(epidermisAbsorption(p, i), i, diag),
                     dermisTotal(dermisAbsorption(p.ch, i), i));
}

std::vector<double> SkinModel::reflectance(const SkinParameters& p, ModelDiagnostics* diag) const {
  std::vector<double> out(grid_.size());
  reflectance(p, out, diag);
  return out;
}

std::vector<double> SkinModel::profile(const SkinParameters& p, std::size_t i,
                                       std::span<const double> rMm,
                                       const ProfileQuadrature& quad) const {
  if (i >= grid_.size()) fail("wavelength index ", i, " is outside the grid");
  Eigen::MatrixXd oneHot = Eigen::MatrixXd::Zero(1, static_cast<Eigen::Index>(grid_.size()));
  oneHot(0, static_cast<Eigen::Index>(i)) = 1.0;
  return weightedProfile(p, oneHot, rMm, quad).front();
}

double SkinModel::belowTransform(const Medium& epi, const Medium& derm, double q,
                                 double* top) const {
  const double d = config_.epidermisThicknessMm;
  const SlabTotals down = multipoleHankel(epi, d, aTop_, aInterfaceDown_, q, poles());
  if (top) *top = down.R;
  const double r2 = dipoleHankel(derm, aDermis_, q);
  if (config_.combination != LayerCombination::Directional)
    return down.T * down.T * r2 / (1.0 - down.R * r2);
  const SlabTotals up = multipoleHankel(epi, d, aInterfaceUp_, aTop_, q, poles());
  return down.T * up.T * r2 / (1.0 - up.R * r2);
}

std::size_t SkinModel::profileTransform(const SkinParameters& p, std::size_t i,
                                        std::span<const double> q, std::span<double> out,
                                        double tail) const {
  if (i >= grid_.size()) fail("wavelength index ", i, " is outside the grid");
  if (out.size() != q.size())
    fail("profile transform output has ", out.size(), " entries for ", q.size(), " frequencies");
  const Medium epi{epidermisAbsorption(p, i), scatterEpi_[i]};
  const Medium derm{dermisAbsorption(p.ch, i), config_.dermisScattering * scatterEpi_[i]};
  const double scale = config_.entranceFresnel ? entranceTransmittance() : 1.0;
  std::fill(out.begin(), out.end(), 0.0);
  double first = 0;
  int small = 0;
  for (std::size_t k = 0; k < q.size(); ++k) {
    double top = 0;
    const double below = belowTransform(epi, derm, q[k], &top);
    out[k] = scale * (top + below);
    if (k == 0) first = std::abs(out[k]);
    small = std::abs(out[k]) < tail * first ? small + 1 : 0;
    if (small >= 3) return k + 1;
  }
  return q.size();
}

std::vector<std::vector<double>> SkinModel::weightedProfile(const SkinParameters& p,
                                                            const Eigen::MatrixXd& weights,
                                                            std::span<const double> rMm,
                                                            const ProfileQuadrature& quad) const {
  if (weights.cols() != static_cast<Eigen::Index>(grid_.size()))
    fail("profile weights have ", weights.cols(), " columns, the grid has ", grid_.size());
  if (quad.qSamples < kMinProfileQSamples || quad.qSamples > kMaxProfileQSamples)
    fail("profile quadrature of ", quad.qSamples, " q samples is outside [", kMinProfileQSamples,
         ", ", kMaxProfileQSamples, "]");
  requireFinite(quad.qMax, "profile q_max");
  for (double r : rMm) {
    requireFinite(r, "profile radius");
    if (r < 0) fail("profile radius must not be negative, got ", r, " mm");
    if (r > kMaxProfileRadiusMm)
      fail("profile radius ", r, " mm is above ", kMaxProfileRadiusMm, " mm");
  }
  const double d = config_.epidermisThicknessMm;
  std::vector<std::size_t> used;  // wavelengths with any weight
  for (Eigen::Index i = 0; i < weights.cols(); ++i)
    if (weights.col(i).cwiseAbs().maxCoeff() > 0) used.push_back(static_cast<std::size_t>(i));
  std::vector<Medium> epi(grid_.size()), derm(grid_.size());
  for (std::size_t i : used) {
    epi[i] = {epidermisAbsorption(p, i), scatterEpi_[i]};
    derm[i] = {dermisAbsorption(p.ch, i), config_.dermisScattering * scatterEpi_[i]};
  }
  auto G = [&](std::size_t i, double q) { return belowTransform(epi[i], derm[i], q, nullptr); };
  double qMax = quad.qMax;
  if (qMax <= 0) {
    // Far enough that every G has decayed by 1e-10 (it falls roughly like e^(-2 q (d - ℓ))).
    qMax = 10.0;
    for (std::size_t i : used) {
      const double g0 = std::abs(G(i, 0.0));
      while (qMax < 1e5 && std::abs(G(i, qMax)) > 1e-10 * g0) qMax *= 1.5;
    }
  }
  const int n = quad.qSamples;
  const double dq = qMax / n;
  const auto rows = static_cast<std::size_t>(weights.rows());
  // Weighted transforms on the q grid: gw[c][k] = Σ_λ w(c, λ) G_λ(q_k).
  std::vector<std::vector<double>> gw(rows,
                                      std::vector<double>(static_cast<std::size_t>(n) + 1, 0.0));
  for (std::size_t i : used)
    for (int k = 0; k <= n; ++k) {
      const double g = G(i, k * dq);
      for (std::size_t c = 0; c < rows; ++c)
        gw[c][static_cast<std::size_t>(k)] +=
            weights(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(i)) * g;
    }
  const double scale = config_.entranceFresnel ? entranceTransmittance() : 1.0;
  std::vector<std::vector<double>> out(rows, std::vector<double>(rMm.size(), 0.0));
  std::vector<double> bessel(static_cast<std::size_t>(n) + 1);
  for (std::size_t ri = 0; ri < rMm.size(); ++ri) {
    const double r = rMm[ri];
    for (int k = 1; k <= n; ++k)
      bessel[static_cast<std::size_t>(k)] = besselJ0(k * dq * r) * (k * dq);
    for (std::size_t c = 0; c < rows; ++c) {
      double sum = 0;  // trapezoid; the q = 0 node has weight q = 0
      for (int k = 1; k <= n; ++k)
        sum += (k == n ? 0.5 : 1.0) * gw[c][static_cast<std::size_t>(k)] *
               bessel[static_cast<std::size_t>(k)];
      double top = 0;
      for (std::size_t i : used)
        top += weights(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(i)) *
               multipoleProfile(epi[i], d, aTop_, aInterfaceDown_, r, poles()).R;
      out[c][ri] = scale * (top + sum * dq / (2.0 * std::numbers::pi));
    }
  }
  // Truncation leaves round-off-sized negative tails at large r (docs/model.md §4); only
  // non-negative weights (single wavelengths, XYZ) may be clamped.
  if (weights.minCoeff() >= 0)
    for (auto& row : out)
      for (double& v : row) v = std::max(0.0, v);
  return out;
}

TabulatedSkinModel::TabulatedSkinModel(const SkinModel& model, int samplesPerWavelength)
    : model_(model), samples_(samplesPerWavelength) {
  if (samples_ < 2) fail("epidermis table needs at least 2 samples per wavelength");
  const auto& c = model.config();
  const std::size_t n = model.grid().size();
  logMin_.resize(n);
  logStep_.resize(n);
  table_.resize(n * static_cast<std::size_t>(samples_));
  // Wavelengths are independent: on all cores (every user builds one before its first pixel).
  parallelFor(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      // σa_epi is multilinear in (Cm, βm, Che, Ch): its extremes over the box are at corners.
      double lo = INFINITY, hi = 0;
      for (double cm : {c.cm.min, c.cm.max})
        for (double b : {c.betam.min, c.betam.max})
          for (double ch : {c.ch.min, c.ch.max})
            for (double che : {c.che.min, c.che.max}) {
              const double s = model.epidermisAbsorption({cm, b, ch, che}, i);
              lo = std::min(lo, s);
              hi = std::max(hi, s);
            }
      logMin_[i] = std::log(lo) - 1e-6;
      logStep_[i] = (std::log(hi) + 1e-6 - logMin_[i]) / (samples_ - 1);
      for (int k = 0; k < samples_; ++k)
        table_[i * static_cast<std::size_t>(samples_) + static_cast<std::size_t>(k)] =
            model.epidermisTotals(std::exp(logMin_[i] + k * logStep_[i]), i);
    }
  });
}

EpidermisTotals TabulatedSkinModel::lookup(double sigmaA, std::size_t i) const {
  const double x = (std::log(sigmaA) - logMin_[i]) / logStep_[i];
  const double clamped = std::clamp(x, 0.0, static_cast<double>(samples_ - 1) - 1e-9);
  const auto k = static_cast<std::size_t>(clamped);
  const double t = clamped - static_cast<double>(k);
  const EpidermisTotals& a = table_[i * static_cast<std::size_t>(samples_) + k];
  const EpidermisTotals& b = table_[i * static_cast<std::size_t>(samples_) + k + 1];
  return {a.rDown + t * (b.rDown - a.rDown), a.tDown + t * (b.tDown - a.tDown),
          a.rUp + t * (b.rUp - a.rUp), a.tUp + t * (b.tUp - a.tUp)};
}

std::vector<double> TabulatedSkinModel::dermisTotals(double ch) const {
  std::vector<double> out(model_.grid().size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = model_.dermisTotal(model_.dermisAbsorption(ch, i), i);
  return out;
}

void TabulatedSkinModel::reflectanceWithDermis(const SkinParameters& p,
                                               std::span<const double> dermis,
                                               std::span<double> out) const {
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = model_.combine(lookup(model_.epidermisAbsorption(p, i), i), dermis[i]);
}

void TabulatedSkinModel::reflectance(const SkinParameters& p, std::span<double> out) const {
  if (out.size() != model_.grid().size()) fail("reflectance buffer does not match the grid");
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = model_.combine(lookup(model_.epidermisAbsorption(p, i), i),
                            model_.dermisTotal(model_.dermisAbsorption(p.ch, i), i));
}

std::vector<double> TabulatedSkinModel::reflectance(const SkinParameters& p) const {
  std::vector<double> out(model_.grid().size());
  reflectance(p, out);
  return out;
}

}  // namespace skin
