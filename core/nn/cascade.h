#pragma once
// Neural parameter estimation (paper §6, Fig. 12): a cascade of small MLPs, Cm first, its estimate
// feeding βm, Che and Ch, βm feeding Che and Ch, Che feeding Ch; plus the RGBAlbedoNNET
// (parameters → the measurement's colour features). Trained on samples interpolated from the
// condition's 4D LUT with Poisson–Gaussian noise injected in linear camera space, so the noise
// passes through the same non-linear CIELAB transform as real pixels (docs/nn.md).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/calib/chart.h"
#include "core/lut/lut.h"
#include "core/nn/mlp.h"
#include "core/nn/train.h"

namespace skin {

enum class NnInput {
  Broadband,      // CIELAB of the broadband shot (or an albedo under a named light)
  BroadbandBlue,  // CIELAB + the isolated blue albedo (the paper's two-shot protocol)
  Antera,         // CIELAB of the Antera albedo (under the rig's Antera illuminant), with the
                  // remapped Cm and Ch given
};
NnInput parseNnInput(std::string_view);  // "broadband" | "broadband+blue" | "antera"
std::string_view nnInputName(NnInput);

// Signal-dependent noise of linear camera values relative to the perfect white: σ² = a·μ + b.
struct NoiseModel {
  // The simulator's default camera: 20 000 e⁻ full well with the white at 0.8, 3 e⁻ read noise.
  double a = 1.0 / 16000, b = std::pow(3.0 / 16000, 2);
};
// Fits σ² = a·μ + b to the 24 patches' means and standard deviations (all channels; saturated
// patches left out), with μ taken relative to the perfect white's green estimated from patch 19
// (reflectance 0.9). Throws naming the chart when too few patches are usable or the fit is
// not positive.
NoiseModel estimateNoise(const ChartSample& chart, const std::string& source = "chart");

struct NnTrainOptions {
  NnInput input = NnInput::BroadbandBlue;
  std::size_t samples = 20000;
  double hiddenDivisor = 100;                 // k of Eq. 2–3
  std::optional<std::pair<int, int>> hidden;  // explicit hidden sizes instead of Huang / k
  NoiseModel noise;
  TrainOptions train;
  static constexpr std::size_t kMinSamples = 50;
  // Throws skin::Error naming the field and its value: fewer than kMinSamples samples, a hidden
  // divisor that is not finite and positive, hidden sizes below 1, negative noise, bad
  // training options (TrainOptions::check). trainCascade checks.
  void check() const;
};

class NnCascade {
 public:
  static constexpr int kFormatVersion = 1;

  NnInput input = NnInput::BroadbandBlue;
  std::string condition;                    // the LUT condition it was trained on
  std::vector<std::string> features;        // L, a, b[, blue]
  std::vector<std::string> targets;         // in cascade order
  Eigen::VectorXd inputOffset, inputScale;  // features (and Antera's Cm, Ch): x' = (x − o)·s
  std::vector<Mlp> nets;                    // one per target
  Mlp albedo;                               // 4 parameters → features (both normalised)
  // The parameter box the outputs are scaled to, as the LUT's axes: low and high of ∛Cm, βm, ∛Ch
  // and Che.
  std::array<double, 8> box{};
  nlohmann::json hashes = nlohmann::json::object();    // model_config, rig, lut
  nlohmann::json training = nlohmann::json::object();  // options and per-network reports
  std::string source = "the network model";            // the file it was loaded from, for messages

  int fixedInputs() const;  // features, plus Cm and Ch for Antera
  // features: n rows of fixedInputs() values (L, a, b[, blue] and, for Antera, the remapped Cm
  // and Ch as concentrations).
  // Returns the parameters, clamped to the model's box. Batched in float on all cores.
  std::vector<SkinParameters> predict(std::span<const double> features, std::size_t n,
                                      const JobContext& ctx = {}) const;
  // The albedo network: parameters → features.
  std::vector<double> albedoFeatures(const SkinParameters& p) const;

  nlohmann::json toJson() const;
  static NnCascade fromJson(const nlohmann::json& j, const std::string& where);
  void save(const std::filesystem::path& path) const;
  static NnCascade load(const std::filesystem::path& path);
  // Throws naming `where` when the model was trained for another model configuration or rig.
  void requireCompatible(const SkinModel& model, const RigProfile& rig,
                         const std::string& where) const;
};

// The LUT condition a cascade for this input (and optional albedo light) is trained on.
// Antera: the rig's Antera illuminant unless `illuminant` names another.
std::string nnLutCondition(NnInput input, const std::optional<std::string>& illuminant,
                           const RigProfile& rig);

NnCascade trainCascade(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                       const NnTrainOptions& options, const JobContext& ctx = {});

}  // namespace skin
