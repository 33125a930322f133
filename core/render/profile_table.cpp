#include "core/render/profile_table.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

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
  if (gaussianSigmasMm.empty()) fail("the fitted form needs at least one Gaussian");
  for (double s : gaussianSigmasMm)
    if (!(s > 0)) fail("Gaussian widths must be positive, got ", s, " mm");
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

ProfileTable ProfileTable::buildOn(const SkinModel& model, LutAxes axes,
                                   const Eigen::Matrix<double, 3, Eigen::Dynamic>& channelWeights,
                                   const ProfileTableOptions& options, const JobContext& ctx) {
  const auto start = std::chrono::steady_clock::now();
  ProfileTable t;
  t.options_ = options;
  t.axes_ = std::move(axes);
  const int shells = options.shells;
  t.edges_.resize(static_cast<std::size_t>(shells) + 1);
  t.edges_[0] = 0;
  for (int k = 1; k <= shells; ++k)
    t.edges_[static_cast<std::size_t>(k)] =
        options.innerMm *
        std::pow(options.reachMm / options.innerMm, (k - 1) / static_cast<double>(shells - 1));
  // Radii: every edge and every shell's geometric middle, for Simpson's rule in ln r (the
  // profile spans decades; shell 0 is integrated in r from r = 0).
  std::vector<double> radii = {0.0, options.innerMm / 2};
  for (int k = 1; k <= shells; ++k) {
    radii.push_back(t.edges_[static_cast<std::size_t>(k)]);
    if (k < shells)
      radii.push_back(std::sqrt(t.edges_[static_cast<std::size_t>(k)] *
                                t.edges_[static_cast<std::size_t>(k) + 1]));
  }
  const Eigen::MatrixXd weights = channelWeights;
  const std::size_t nodes = t.axes_.entries();
  const std::size_t gs = options.gaussianSigmasMm.size();
  t.shapes_.assign(nodes * 3 * static_cast<std::size_t>(shells), 0.0f);
  t.gaussians_.assign(nodes * 3 * gs, 0.0f);
  t.stats_.assign(nodes, {});
  // The Gaussian basis in shell space (shared by every node).
  Eigen::MatrixXd basis(shells, static_cast<Eigen::Index>(gs));
  for (int k = 0; k < shells; ++k)
    for (std::size_t j = 0; j < gs; ++j)
      basis(k, static_cast<Eigen::Index>(j)) = gaussianShellEnergy(
          options.gaussianSigmasMm[j], t.edges_[static_cast<std::size_t>(k)],
          k + 1 == shells ? INFINITY : t.edges_[static_cast<std::size_t>(k) + 1]);
  const TabulatedSkinModel fast(model);
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "scattering profiles";
  parallelFor(
      nodes,
      [&](std::size_t b, std::size_t e) {
        std::vector<double> refl(model.grid().size());
        for (std::size_t node = b; node < e; ++node) {
          const SkinParameters p = t.parametersAt(node);
          const auto prof = model.weightedProfile(p, weights, radii, {options.qSamples, 0.0});
          fast.reflectance(p, refl);
          const Eigen::Map<const Eigen::VectorXd> rv(refl.data(),
                                                     static_cast<Eigen::Index>(refl.size()));
          const Eigen::Vector3d albedo = channelWeights * rv;
          NodeStats& st = t.stats_[node];
          for (int c = 0; c < 3; ++c) {
            const auto& r = prof[static_cast<std::size_t>(c)];
            auto f = [&](std::size_t i) { return r[i] * radii[i] * radii[i]; };  // R r² (d ln r)
            Eigen::VectorXd energy(shells);
            // Shell 0: 2π ∫ R r dr over [0, inner] by Simpson in r.
            const double h = options.innerMm;
            energy[0] = 2 * std::numbers::pi * h / 6 * (0 + 4 * r[1] * (h / 2) + r[2] * h);
            for (int k = 1; k < shells; ++k) {
              const std::size_t i0 = 2 + 2 * static_cast<std::size_t>(k - 1);
              const double dl = std::log(t.edges_[static_cast<std::size_t>(k) + 1] /
                                         t.edges_[static_cast<std::size_t>(k)]);
              energy[k] = 2 * std::numbers::pi * dl / 6 * (f(i0) + 4 * f(i0 + 1) + f(i0 + 2));
            }
            const double total = energy.sum();
            st.integrated[static_cast<std::size_t>(c)] = total;
            st.albedo[static_cast<std::size_t>(c)] = albedo[c];
            const Eigen::VectorXd shape = std::abs(total) > 1e-12
                                              ? Eigen::VectorXd(energy / total)
                                              : Eigen::VectorXd::Unit(shells, 0);
            const std::vector<double> fitted = nonNegativeLeastSquaresActiveSet(basis, shape);
            Eigen::VectorXd a = Eigen::Map<const Eigen::VectorXd>(
                fitted.data(), static_cast<Eigen::Index>(fitted.size()));
            if (a.sum() <= 0) a = Eigen::VectorXd::Unit(static_cast<Eigen::Index>(gs), 0);
            a /= a.sum();
            st.fitError[static_cast<std::size_t>(c)] = 0.5 * (shape - basis * a).cwiseAbs().sum();
            float* sOut = &t.shapes_[(node * 3 + static_cast<std::size_t>(c)) *
                                     static_cast<std::size_t>(shells)];
            for (int k = 0; k < shells; ++k) sOut[k] = static_cast<float>(shape[k]);
            float* gOut = &t.gaussians_[(node * 3 + static_cast<std::size_t>(c)) * gs];
            for (std::size_t j = 0; j < gs; ++j)
              gOut[j] = static_cast<float>(a[static_cast<Eigen::Index>(j)]);
          }
        }
      },
      work, 1);
  t.buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
