#include "core/render/profile_table.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>

#include "core/render/spectral_profiles.h"
#include "core/rig/rig_profile.h"
#include "core/util/error.h"

namespace skin {

double gaussianShellEnergy(double sigma, double a, double b) {
  const double s2 = 2 * sigma * sigma;
  const double ea = std::exp(-a * a / s2);
  const double eb = std::isinf(b) ? 0.0 : std::exp(-b * b / s2);
  return ea - eb;
}

void ProfileTableOptions::check() const {
  if (shells < 4 || shells > 400) fail("profile table shells must be within 4..400, got ", shells);
  if (!(innerMm > 0) || !(reachMm > innerMm))
    fail("profile table radii need 0 < inner < reach, got ", innerMm, " and ", reachMm, " mm");
  for (int b : bins)
    if (b < 1 || b > 64) fail("profile table bins must be within 1..64, got ", b);
  if (qSamples < SkinModel::kMinProfileQSamples || qSamples > SkinModel::kMaxProfileQSamples)
    fail("profile table qSamples must be within ", SkinModel::kMinProfileQSamples, "..",
         SkinModel::kMaxProfileQSamples, ", got ", qSamples);
  if (!(hankelSpacing > 0) || hankelSpacing > 0.5)
    fail("profile table hankelSpacing must be within (0, 0.5], got ", hankelSpacing);
  if (gaussianSigmasMm.empty()) fail("the fitted form needs at least one Gaussian");
  for (double s : gaussianSigmasMm)
    if (!(s > 0)) fail("Gaussian widths must be positive, got ", s, " mm");
}

std::string ProfileTableOptions::key() const {
  std::ostringstream k;
  k.precision(17);
  k << (method == ProfileMethod::Hankel ? "hankel:" : "reference:")
    << (method == ProfileMethod::Hankel ? hankelSpacing : qSamples) << " bins";
  for (int b : bins) k << ' ' << b;
  k << " shells " << shells << ' ' << innerMm << ' ' << reachMm << " sigmas";
  for (double g : gaussianSigmasMm) k << ' ' << g;
  return k.str();
}

std::vector<double> ProfileTable::shellEdges(const ProfileTableOptions& o) {
  std::vector<double> edges(static_cast<std::size_t>(o.shells) + 1, 0.0);
  for (int k = 1; k <= o.shells; ++k)
    edges[static_cast<std::size_t>(k)] =
        o.innerMm * std::pow(o.reachMm / o.innerMm, (k - 1) / static_cast<double>(o.shells - 1));
  return edges;
}

ProfileTable ProfileTable::build(const SkinModel& model,
                                 const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                 const ProfileTableOptions& options, const JobContext& ctx) {
  options.check();
  return buildOn(model, LutAxes::uniform(model.config(), options.bins), weights, options, ctx);
}

ProfileTable ProfileTable::buildAt(const SkinModel& model,
                                   const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                   const SkinParameters& p, const ProfileTableOptions& options,
                                   const JobContext& ctx) {
  options.check();
  const SkinParameters q = model.checkParameters(p, RangePolicy::Clamp);
  LutAxes axes{{std::cbrt(q.cm)}, {q.betam}, {std::cbrt(q.ch)}, {q.che}};
  ProfileTable t = buildOn(model, std::move(axes), weights, options, ctx);
  t.options_.bins = {1, 1, 1, 1};
  return t;
}

ProfileTable ProfileTable::fromSpectral(const SpectralProfiles& spectral, const SkinModel& model,
                                        const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                        const ProfileTableOptions& options) {
  options.check();
  return weighted(spectral, LutAxes::uniform(model.config(), options.bins), weights, options);
}

ProfileTable ProfileTable::buildOn(const SkinModel& model, LutAxes axes,
                                   const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                   const ProfileTableOptions& options, const JobContext& ctx) {
  const auto start = std::chrono::steady_clock::now();
  ProfileTable t;
  if (options.method == ProfileMethod::Hankel) {
    const SpectralProfiles spectral =
        SpectralProfiles::build(model, axes, shellEdges(options), options.hankelSpacing, ctx);
    t = weighted(spectral, std::move(axes), weights, options);
  } else {
    t.options_ = options;
    t.axes_ = std::move(axes);
    t.allocate();
    t.buildReference(model, weights, ctx);
  }
  t.buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return t;
}

void ProfileTable::allocate() {
  edges_ = shellEdges(options_);
  const std::size_t nodes = axes_.entries();
  shapes_.assign(nodes * 3 * static_cast<std::size_t>(options_.shells), 0.0f);
  gaussians_.assign(nodes * 3 * options_.gaussianSigmasMm.size(), 0.0f);
  stats_.assign(nodes, {});
}

// The Gaussian basis in shell space (shared by every node): each width's energy per shell, the
// last shell reaching to infinity.
Eigen::MatrixXd ProfileTable::gaussianBasis() const {
  const int shells = options_.shells;
  const std::size_t gs = options_.gaussianSigmasMm.size();
  Eigen::MatrixXd basis(shells, static_cast<Eigen::Index>(gs));
  for (int k = 0; k < shells; ++k)
    for (std::size_t j = 0; j < gs; ++j)
      basis(k, static_cast<Eigen::Index>(j)) =
          gaussianShellEnergy(options_.gaussianSigmasMm[j], edges_[static_cast<std::size_t>(k)],
                              k + 1 == shells ? INFINITY : edges_[static_cast<std::size_t>(k) + 1]);
  return basis;
}

void ProfileTable::storeNode(std::size_t node, int c, const Eigen::VectorXd& energy, double albedo,
                             const Eigen::MatrixXd& basis) {
  const int shells = options_.shells;
  const std::size_t gs = options_.gaussianSigmasMm.size();
  const double total = energy.sum();
  NodeStats& st = stats_[node];
  st.integrated[static_cast<std::size_t>(c)] = total;
  st.albedo[static_cast<std::size_t>(c)] = albedo;
  const Eigen::VectorXd shape =
      std::abs(total) > 1e-12 ? Eigen::VectorXd(energy / total) : Eigen::VectorXd::Unit(shells, 0);
  const std::vector<double> fitted = nonNegativeLeastSquaresActiveSet(basis, shape);
  Eigen::VectorXd a =
      Eigen::Map<const Eigen::VectorXd>(fitted.data(), static_cast<Eigen::Index>(fitted.size()));
  if (a.sum() <= 0) a = Eigen::VectorXd::Unit(static_cast<Eigen::Index>(gs), 0);
  a /= a.sum();
  st.fitError[static_cast<std::size_t>(c)] = 0.5 * (shape - basis * a).cwiseAbs().sum();
  float* sOut =
      &shapes_[(node * 3 + static_cast<std::size_t>(c)) * static_cast<std::size_t>(shells)];
  for (int k = 0; k < shells; ++k) sOut[k] = static_cast<float>(shape[k]);
  float* gOut = &gaussians_[(node * 3 + static_cast<std::size_t>(c)) * gs];
  for (std::size_t j = 0; j < gs; ++j)
    gOut[j] = static_cast<float>(a[static_cast<Eigen::Index>(j)]);
}

// A light weights the spectral shell energies: channel c of shell k is Σ_λ w(c, λ) E_λ[k]
// (non-negative weights; round-off-sized negative tails are clamped as the reference does).
ProfileTable ProfileTable::weighted(const SpectralProfiles& spectral, LutAxes axes,
                                    const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                                    const ProfileTableOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  ProfileTable t;
  t.options_ = options;
  t.axes_ = std::move(axes);
  if (spectral.nodes() != t.axes_.entries() ||
      spectral.shells() != static_cast<std::size_t>(options.shells) ||
      spectral.wavelengths() != static_cast<std::size_t>(weights.cols()))
    fail("spectral profiles of ", spectral.nodes(), " nodes, ", spectral.shells(), " shells and ",
         spectral.wavelengths(), " wavelengths do not fit a table of ", t.axes_.entries(),
         " nodes, ", options.shells, " shells and ", weights.cols(), " weighted wavelengths");
  t.allocate();
  const Eigen::MatrixXd basis = t.gaussianBasis();
  const auto shells = static_cast<Eigen::Index>(options.shells);
  const std::size_t wavelengths = spectral.wavelengths();
  parallelFor(t.axes_.entries(), [&](std::size_t b, std::size_t e) {
    Eigen::MatrixXd energy(3, shells);
    for (std::size_t node = b; node < e; ++node) {
      energy.setZero();
      Eigen::Vector3d albedo = Eigen::Vector3d::Zero();
      const auto a = spectral.albedo(node);
      for (std::size_t i = 0; i < wavelengths; ++i) {
        const Eigen::Map<const Eigen::RowVectorXd> row(spectral.energies(node, i).data(), shells);
        const Eigen::Vector3d w = weights.col(static_cast<Eigen::Index>(i));
        energy += w * row;
        albedo += w * a[i];
      }
      for (int c = 0; c < 3; ++c)
        t.storeNode(node, c, energy.row(c).transpose().cwiseMax(0.0), albedo[c], basis);
    }
  });
  t.buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return t;
}

// The reference: per node, the light-weighted profile at every shell edge and middle (Simpson's
// rule in ln r; shell 0 in r from r = 0), the albedo from the tabulated model.
void ProfileTable::buildReference(const SkinModel& model, const Eigen::MatrixXd& weights,
                                  const JobContext& ctx) {
  const int shells = options_.shells;
  std::vector<double> radii = {0.0, options_.innerMm / 2};
  for (int k = 1; k <= shells; ++k) {
    radii.push_back(edges_[static_cast<std::size_t>(k)]);
    if (k < shells)
      radii.push_back(
          std::sqrt(edges_[static_cast<std::size_t>(k)] * edges_[static_cast<std::size_t>(k) + 1]));
  }
  const Eigen::MatrixXd basis = gaussianBasis();
  const TabulatedSkinModel fast(model);
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "scattering profiles";
  parallelFor(
      axes_.entries(),
      [&](std::size_t b, std::size_t e) {
        std::vector<double> refl(model.grid().size());
        for (std::size_t node = b; node < e; ++node) {
          const SkinParameters p = parametersAt(node);
          const auto prof = model.weightedProfile(p, weights, radii, {options_.qSamples, 0.0});
          fast.reflectance(p, refl);
          const Eigen::Map<const Eigen::VectorXd> rv(refl.data(),
                                                     static_cast<Eigen::Index>(refl.size()));
          const Eigen::Vector3d albedo = weights * rv;
          for (int c = 0; c < 3; ++c) {
            const auto& r = prof[static_cast<std::size_t>(c)];
            auto f = [&](std::size_t i) { return r[i] * radii[i] * radii[i]; };  // R r² (d ln r)
            Eigen::VectorXd energy(shells);
            const double h = options_.innerMm;
            energy[0] = 2 * std::numbers::pi * h / 6 * (0 + 4 * r[1] * (h / 2) + r[2] * h);
            for (int k = 1; k < shells; ++k) {
              const std::size_t i0 = 2 + 2 * static_cast<std::size_t>(k - 1);
              const double dl = std::log(edges_[static_cast<std::size_t>(k) + 1] /
                                         edges_[static_cast<std::size_t>(k)]);
              energy[k] = 2 * std::numbers::pi * dl / 6 * (f(i0) + 4 * f(i0 + 1) + f(i0 + 2));
            }
            storeNode(node, c, energy, albedo[c], basis);
          }
        }
      },
      work, 1);
}

ProfileTable ProfileTable::fromData(const SkinModel& model, const ProfileTableOptions& options,
                                    std::vector<float> shapes, std::vector<float> gaussians,
                                    std::vector<NodeStats> stats) {
  options.check();
  ProfileTable t;
  t.options_ = options;
  t.axes_ = LutAxes::uniform(model.config(), options.bins);
  t.allocate();
  if (shapes.size() != t.shapes_.size() || gaussians.size() != t.gaussians_.size() ||
      stats.size() != t.stats_.size())
    fail("profile table data of ", shapes.size(), " shell and ", gaussians.size(),
         " Gaussian values for ", stats.size(), " nodes does not fit ", t.axes_.entries(),
         " nodes of ", options.shells, " shells and ", options.gaussianSigmasMm.size(),
         " Gaussians");
  t.shapes_ = std::move(shapes);
  t.gaussians_ = std::move(gaussians);
  t.stats_ = std::move(stats);
  return t;
}

SkinParameters ProfileTable::parametersAt(std::size_t node) const {
  return axes_.parametersAt(node);
}

void ProfileTable::interpolate(const SkinParameters& p, const std::vector<float>& data,
                               std::size_t stride, std::span<float> out) const {
  thread_local std::vector<double> values;
  values.resize(stride);
  axes_.interpolate(p, data, stride, values);
  for (std::size_t f = 0; f < stride; ++f) out[f] = static_cast<float>(values[f]);
}

void ProfileTable::shape(const SkinParameters& p, std::span<float> out) const {
  if (out.size() != 3 * static_cast<std::size_t>(options_.shells))
    fail("profile shape output needs ", 3 * options_.shells, " values");
  interpolate(p, shapes_, out.size(), out);
}

void ProfileTable::gaussianWeights(const SkinParameters& p, std::span<float> out) const {
  if (out.size() != 3 * options_.gaussianSigmasMm.size())
    fail("Gaussian weight output needs ", 3 * options_.gaussianSigmasMm.size(), " values");
  interpolate(p, gaussians_, out.size(), out);
}

int ProfileTable::shellOf(double r) const {
  if (r >= edges_.back()) return -1;
  if (r < edges_[1]) return 0;
  const double k = 1 + std::log(r / options_.innerMm) /
                           std::log(options_.reachMm / options_.innerMm) * (options_.shells - 1);
  return std::clamp(static_cast<int>(k), 1, options_.shells - 1);
}

double ProfileTable::shellDensity(std::span<const float> shape, int k) const {
  const double a = edges_[static_cast<std::size_t>(k)], b = edges_[static_cast<std::size_t>(k) + 1];
  return shape[static_cast<std::size_t>(k)] / (std::numbers::pi * (b * b - a * a));
}

double ProfileTable::energyWithin(std::span<const float> shape, double r) const {
  if (r <= 0) return 0;
  double e = 0;
  for (int k = 0; k < options_.shells; ++k) {
    const double a = edges_[static_cast<std::size_t>(k)],
                 b = edges_[static_cast<std::size_t>(k) + 1];
    if (r >= b) {
      e += shape[static_cast<std::size_t>(k)];
      continue;
    }
    e += shape[static_cast<std::size_t>(k)] * (r * r - a * a) / (b * b - a * a);
    break;
  }
  return e;
}

double ProfileTable::maxFitError() const {
  double m = 0;
  for (const auto& s : stats_)
    for (double v : s.fitError) m = std::max(m, v);
  return m;
}

double ProfileTable::meanFitError() const {
  double sum = 0;
  for (const auto& s : stats_)
    for (double v : s.fitError) sum += v;
  return stats_.empty() ? 0 : sum / (3.0 * static_cast<double>(stats_.size()));
}

}  // namespace skin
