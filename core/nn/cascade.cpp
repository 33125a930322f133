#include "core/nn/cascade.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <random>

#include "core/color/colorimetry.h"
#include "core/maps/pixels.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/memory.h"

namespace skin {
namespace {

// Parameter p (0 Cm, 1 βm, 2 Ch, 3 Che) ↔ the LUT's axis value (cube roots for Cm and Ch).
double toAxis(int p, double v) {
  return p == 0 || p == 2 ? std::cbrt(v) : v;
}
double fromAxis(int p, double v) {
  return p == 0 || p == 2 ? v * v * v : v;
}
int parameterIndex(const std::string& name) {
  if (name == "Cm") return 0;
  if (name == "betam") return 1;
  if (name == "Ch") return 2;
  if (name == "Che") return 3;
  fail("unknown parameter '", name, "'");
}
double get(const SkinParameters& s, int p) {
  return p == 0 ? s.cm : p == 1 ? s.betam : p == 2 ? s.ch : s.che;
}
void set(SkinParameters& s, int p, double v) {
  (p == 0 ? s.cm : p == 1 ? s.betam : p == 2 ? s.ch : s.che) = v;
}

// Linear camera space of a condition: the rig camera for the LED sphere (perfect white's green
// = 1), linear display sRGB under the light otherwise.
struct NoiseSpace {
  Mat3 toXyz, fromXyz;
  Vec3 white;
  double blueWhite = 1;
};
NoiseSpace noiseSpace(const std::string& condition, const RigProfile& rig,
                      const WavelengthGrid& g) {
  NoiseSpace s;
  if (condition == "led-sphere") {
    const RigColorimetry rc = rigColorimetry(rig, g);
    s.toXyz = rc.cameraToXyz;
    s.white = rc.white;
    s.blueWhite = rc.blueWhite;
  } else {
    const std::string light = condition == "antera" ? rig.anteraIlluminant : condition;
    s.white = Colorimeter(loadObserver("2", g), loadIlluminant(light, g)).white();
    s.toXyz = displaySrgbToXyzUnder(s.white, rig.cat);
  }
  s.fromXyz = s.toXyz.inverse();
  return s;
}

}  // namespace

NnInput parseNnInput(std::string_view s) {
  if (s == "broadband") return NnInput::Broadband;
  if (s == "broadband+blue") return NnInput::BroadbandBlue;
  if (s == "antera") return NnInput::Antera;
  fail("input '", s, "': expected broadband, broadband+blue or antera");
}

std::string_view nnInputName(NnInput i) {
  switch (i) {
    case NnInput::Broadband:
      return "broadband";
    case NnInput::BroadbandBlue:
      return "broadband+blue";
    case NnInput::Antera:
      return "antera";
  }
  return "?";
}

std::string nnLutCondition(NnInput input, const std::optional<std::string>& illuminant,
                           const RigProfile& rig) {
  // The Antera import searches a LUT of its albedo light (docs/formats.md, antera import).
  if (input == NnInput::Antera) {
    if (illuminant && *illuminant != rig.anteraIlluminant)
      fail("the antera input is the albedo under the rig's Antera illuminant (",
           rig.anteraIlluminant, "); set antera_illuminant in the rig profile instead of '",
           *illuminant, "'");
    return rig.anteraIlluminant;
  }
  if (input == NnInput::BroadbandBlue) {
    if (illuminant)
      fail("the broadband+blue input is the LED sphere's; --illuminant does not apply");
    return "led-sphere";
  }
  return illuminant ? *illuminant : "led-sphere";
}

NoiseModel estimateNoise(const ChartSample& chart, const std::string& source) {
  if (chart.patches.size() != 24) fail(source, ": a chart has 24 patches");
  if (chart.patches[18].saturated)
    fail(source, ": the white patch (19) is saturated; the noise needs an unclipped chart");
  const double white = chart.patches[18].rgb[1] / 0.9;
  if (!(white > 0)) fail(source, ": the white patch (19) holds no signal");
  std::vector<std::pair<double, double>> pts;  // (μ, σ²) relative to the white
  for (const auto& p : chart.patches) {
    if (p.saturated) continue;
    for (int c = 0; c < 3; ++c)
      if (p.rgb[c] > 0) pts.emplace_back(p.rgb[c] / white, std::pow(p.stddev[c] / white, 2));
  }
  if (pts.size() < 6) fail(source, ": too few unsaturated patches to estimate the noise");
  // Least squares σ² = a μ + b, then clamped to non-negative (a flat chart has no texture).
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [x, y] : pts) {
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double n = static_cast<double>(pts.size());
  const double den = n * sxx - sx * sx;
  NoiseModel m;
  m.a = den > 0 ? (n * sxy - sx * sy) / den : 0;
  m.b = (sy - m.a * sx) / n;
  if (m.a < 0) {  // no signal dependence visible: constant noise
    m.a = 0;
    m.b = sy / n;
  }
  m.b = std::max(m.b, 0.0);
  if (!(m.a > 0 || m.b > 0)) fail(source, ": the chart shows no noise to model");
  return m;
}

int NnCascade::fixedInputs() const {
  return static_cast<int>(features.size()) + (input == NnInput::Antera ? 2 : 0);
}

void NnTrainOptions::check() const {
  if (samples < kMinSamples) fail("training needs at least 50 samples, got ", samples);
  if (!(hiddenDivisor > 0) || !std::isfinite(hiddenDivisor))
    fail("the hidden-size divisor (hiddenDivisor) must be finite and positive, got ",
         hiddenDivisor);
  if (hidden && (hidden->first < 1 || hidden->second < 1))
    fail("the hidden sizes must be at least 1, got ", hidden->first, ",", hidden->second);
  if (!(noise.a >= 0 && noise.b >= 0) || !std::isfinite(noise.a) || !std::isfinite(noise.b))
    fail("noise parameters must be >= 0, got a = ", noise.a, ", b = ", noise.b);
  train.check();
}

namespace {

// Training samples: parameters uniform over the LUT's axes (P, as axis values), features
// interpolated from the LUT (Fclean), then noise in linear camera space (Poisson–Gaussian) and
// back to CIELAB (F).
struct Samples {
  Eigen::MatrixXd P, F, Fclean;
};

Samples drawSamples(const NnCascade& net, const Lut& lut, const RigProfile& rig,
                    const NoiseSpace& space, const NnTrainOptions& o, int dims) {
  const auto n = static_cast<Eigen::Index>(o.samples);
  std::mt19937_64 rng(o.train.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 1);
  Samples out{Eigen::MatrixXd(4, n), Eigen::MatrixXd(dims, n), Eigen::MatrixXd(dims, n)};
  Eigen::MatrixXd &P = out.P, &F = out.F, &Fclean = out.Fclean;
  for (Eigen::Index i = 0; i < n; ++i) {
    SkinParameters p;
    for (int k = 0; k < 4; ++k) {
      const double v = net.box[2 * k] + u01(rng) * (net.box[2 * k + 1] - net.box[2 * k]);
      P(k, i) = v;
      set(p, k, fromAxis(k, v));
    }
    const std::vector<double> f = lut.interpolate(p);
    Vec3 lab(f[0], f[1], f[2]);
    for (int c = 0; c < dims; ++c) Fclean(c, i) = f[static_cast<std::size_t>(c)];
    const Vec3 clean = space.fromXyz * labToXyz(lab, space.white);
    Vec3 rgb = clean;
    auto noisy = [&](double v) {
      return v + std::sqrt(std::max(0.0, o.noise.a * v + o.noise.b)) * gauss(rng);
    };
    for (int c = 0; c < 3; ++c) rgb[c] = noisy(clean[c]);
    lab = xyzToLab(space.toXyz * rgb, space.white);
    for (int c = 0; c < 3; ++c) F(c, i) = lab[c];
    if (dims == 4) {
      // Both shots as the rig takes them (Eq. 1): the broadband+blue shot's camera blue is
      // δ·broadband + the blue LED's signal, with its own noise; the isolation subtracts δ times
      // the broadband shot's noisy blue (the same draw as in L, a, b above) and clamps at 0.
      const double delta = rig.blueMixDelta;
      const double mix = noisy(delta * clean[2] + f[3] * space.blueWhite);
      F(3, i) = std::max(0.0, mix - delta * rgb[2]) / space.blueWhite;
    }
  }
  return out;
}

// The networks' fixed inputs: the features (and, for Antera, the given Cm and Ch axes), scaled
// to [-1, 1]; the offsets and scales go into `net`.
Eigen::MatrixXd normalisedInputs(NnCascade& net, const Samples& s, int dims) {
  const int fixed = net.fixedInputs();
  const Eigen::Index n = s.P.cols();
  Eigen::MatrixXd Xfixed(fixed, n);
  Xfixed.topRows(dims) = s.F;
  if (net.input == NnInput::Antera) {
    Xfixed.row(dims) = s.P.row(0);
    Xfixed.row(dims + 1) = s.P.row(2);
  }
  net.inputOffset.resize(fixed);
  net.inputScale.resize(fixed);
  for (int r = 0; r < fixed; ++r) {
    const double lo = Xfixed.row(r).minCoeff(), hi = Xfixed.row(r).maxCoeff();
    net.inputOffset[r] = 0.5 * (lo + hi);
    net.inputScale[r] = hi > lo ? 2.0 / (hi - lo) : 1.0;
    Xfixed.row(r) = (Xfixed.row(r).array() - net.inputOffset[r]) * net.inputScale[r];
  }
  return Xfixed;
}

// A parameter's axis values scaled from the LUT's box to [-1, 1].
Eigen::RowVectorXd normalisedTarget(const NnCascade& net, const Samples& s, int k) {
  const double lo = net.box[2 * k], hi = net.box[2 * k + 1];
  return Eigen::RowVectorXd(((s.P.row(k).array() - lo) / std::max(hi - lo, 1e-300)) * 2 - 1);
}

nlohmann::json reportOf(const TrainReport& rep, const std::string& target, const Mlp& mlp) {
  nlohmann::json r = rep.toJson();
  r["target"] = target;
  r["sizes"] = mlp.sizes();
  return r;
}

}  // namespace

NnCascade trainCascade(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                       const NnTrainOptions& o, const JobContext& ctx) {
  o.check();
  // broadband+blue needs the LED sphere's LUT, antera an albedo light's; broadband takes either.
  const bool fits = o.input == NnInput::BroadbandBlue ? lut.condition == "led-sphere"
                    : o.input == NnInput::Antera      ? lut.condition != "led-sphere"
                                                      : true;
  if (!fits)
    fail("a ", nnInputName(o.input), " network cannot be trained on a '", lut.condition, "' LUT");
  if (lut.hashes.value("model_config", "") != model.config().hash())
    fail("the LUT was built for model configuration ", lut.hashes.value("model_config", "?"),
         ", this run uses ", model.config().hash());
  NnCascade net;
  net.input = o.input;
  net.condition = lut.condition;
  const int dims = o.input == NnInput::BroadbandBlue ? 4 : 3;
  if (static_cast<int>(lut.featureCount()) < dims)
    fail("the LUT has ", lut.featureCount(), " features; the input needs ", dims);
  net.features.assign(lut.featureNames.begin(), lut.featureNames.begin() + dims);
  net.targets = o.input == NnInput::Antera ? std::vector<std::string>{"betam", "Che"}
                                           : std::vector<std::string>{"Cm", "betam", "Che", "Ch"};
  const LutAxes& ax = lut.axes;
  net.box = {ax.cubeRootCm.front(), ax.cubeRootCm.back(), ax.betam.front(), ax.betam.back(),
             ax.cubeRootCh.front(), ax.cubeRootCh.back(), ax.che.front(),   ax.che.back()};
  const NoiseSpace space = noiseSpace(lut.condition, rig, model.grid());
  const Samples samples = drawSamples(net, lut, rig, space, o, dims);
  const Eigen::Index n = samples.P.cols();

  nlohmann::json reports = nlohmann::json::array();
  Eigen::MatrixXd X = normalisedInputs(net, samples, dims);
  std::mt19937_64 init(o.train.seed + 17);
  // As trainMlp splits: n − ⌊f·n⌋ samples train.
  const std::size_t trainSamples =
      o.samples -
      static_cast<std::size_t>(o.train.validationFraction * static_cast<double>(o.samples));
  // Each network's share of the progress bar: the cascade's, then the albedo network's.
  const double share = 1.0 / static_cast<double>(net.targets.size() + 1);
  for (std::size_t t = 0; t < net.targets.size(); ++t) {
    const int k = parameterIndex(net.targets[t]);
    const auto [h1, h2] = o.hidden ? *o.hidden : huangHiddenSizes(trainSamples, 1, o.hiddenDivisor);
    Mlp mlp({static_cast<int>(X.rows()), h1, h2, 1}, init);
    const JobContext stage =
        ctx.sub(static_cast<double>(t) * share, static_cast<double>(t + 1) * share,
                "training the " + net.targets[t] + " network");
    const TrainReport rep = trainMlp(mlp, X, normalisedTarget(net, samples, k), o.train, stage);
    reports.push_back(reportOf(rep, net.targets[t], mlp));
    // The next networks see this one's predictions, as they will at inference (docs/nn.md).
    Eigen::MatrixXd next(X.rows() + 1, n);
    next.topRows(X.rows()) = X;
    for (Eigen::Index i = 0; i < n; ++i) next(X.rows(), i) = mlp.forward(X.col(i))[0];
    X = std::move(next);
    net.nets.push_back(std::move(mlp));
  }
  // RGBAlbedoNNET: the four parameters (normalised) → the clean features (normalised).
  Eigen::MatrixXd Pn(4, n), Fn(dims, n);
  for (int k = 0; k < 4; ++k) Pn.row(k) = normalisedTarget(net, samples, k);
  for (int c = 0; c < dims; ++c)
    Fn.row(c) = (samples.Fclean.row(c).array() - net.inputOffset[c]) * net.inputScale[c];
  {
    const auto [h1, h2] =
        o.hidden ? *o.hidden : huangHiddenSizes(trainSamples, dims, o.hiddenDivisor);
    net.albedo = Mlp({4, h1, h2, dims}, init);
    const JobContext stage = ctx.sub(1.0 - share, 1.0, "training the albedo network");
    const TrainReport rep = trainMlp(net.albedo, Pn, Fn, o.train, stage);
    reports.push_back(reportOf(rep, "albedo", net.albedo));
  }
  net.hashes = {{"model_config", model.config().hash()}, {"rig", rig.hash()}, {"lut", lut.hashes}};
  net.training = {{"samples", o.samples},
                  {"hidden_divisor", o.hiddenDivisor},
                  {"noise", {{"a", o.noise.a}, {"b", o.noise.b}}},
                  {"method", o.train.method},
                  {"seed", o.train.seed},
                  {"epochs_max", o.train.epochs},
                  {"networks", reports}};
  return net;
}

std::vector<SkinParameters> NnCascade::predict(std::span<const double> in, std::size_t n,
                                               const JobContext& ctx) const {
  const int fixed = fixedInputs();
  if (in.size() != n * static_cast<std::size_t>(fixed))
    fail("network input: expected ", n, " rows of ", fixed, " values, got ", in.size());
  // On huge pages: 4M estimates are 134 MB, whose 4 KiB first touches cost more than the
  // inference on a virtual machine.
  std::vector<SkinParameters> out = largeVector<SkinParameters>(n);
  const std::size_t block = 8192, blocks = (n + block - 1) / block;
  const int total = fixed + static_cast<int>(targets.size());
  parallelFor(
      blocks,
      [&](std::size_t b, std::size_t e) {
        Eigen::MatrixXf X(total, static_cast<Eigen::Index>(block));
        for (std::size_t blk = b; blk < e; ++blk) {
          const std::size_t first = blk * block, count = std::min(block, n - first);
          const auto cols = static_cast<Eigen::Index>(count);
          const int dims = static_cast<int>(features.size());
          for (Eigen::Index i = 0; i < cols; ++i)
            for (int r = 0; r < fixed; ++r) {
              double v =
                  in[(first + static_cast<std::size_t>(i)) * static_cast<std::size_t>(fixed) +
                     static_cast<std::size_t>(r)];
              if (!std::isfinite(v))
                fail(source, ": input row ", first + static_cast<std::size_t>(i), " is not finite");
              if (r >= dims) v = std::cbrt(v);  // Antera's Cm, Ch enter as their LUT axes
              // Far outside the training range a tanh net extrapolates flat; keep float finite.
              X(r, i) =
                  static_cast<float>(std::clamp((v - inputOffset[r]) * inputScale[r], -4.0, 4.0));
            }
          for (std::size_t t = 0; t < nets.size(); ++t) {
            const int rows = fixed + static_cast<int>(t);
            X.row(rows).head(cols) = nets[t].predict(X.topRows(rows).leftCols(cols)).row(0);
          }
          for (Eigen::Index i = 0; i < cols; ++i) {
            SkinParameters p;
            if (input == NnInput::Antera) {  // Cm and Ch are given, not estimated: passed through
              const std::size_t row =
                  (first + static_cast<std::size_t>(i)) * static_cast<std::size_t>(fixed);
              for (int k : {0, 2}) {
                const std::size_t r = features.size() + (k == 0 ? 0 : 1);
                const double lo = box[static_cast<std::size_t>(2 * k)],
                             hi = box[static_cast<std::size_t>(2 * k + 1)];
                set(p, k, fromAxis(k, std::clamp(std::cbrt(in[row + r]), lo, hi)));
              }
            }
            for (std::size_t t = 0; t < targets.size(); ++t) {
              const int k = parameterIndex(targets[t]);
              const double lo = box[static_cast<std::size_t>(2 * k)],
                           hi = box[static_cast<std::size_t>(2 * k + 1)];
              const double v =
                  std::clamp(lo + (X(fixed + static_cast<int>(t), i) + 1) / 2 * (hi - lo), lo, hi);
              set(p, k, fromAxis(k, v));
            }
            out[first + static_cast<std::size_t>(i)] = p;
          }
        }
      },
      ctx, 1);
  return out;
}

std::vector<double> NnCascade::albedoFeatures(const SkinParameters& p) const {
  Eigen::VectorXd x(4);
  for (int k = 0; k < 4; ++k) {
    const double lo = box[static_cast<std::size_t>(2 * k)],
                 hi = box[static_cast<std::size_t>(2 * k + 1)];
    x[k] = (toAxis(k, get(p, k)) - lo) / std::max(hi - lo, 1e-300) * 2 - 1;
  }
  const Eigen::VectorXd y = albedo.forward(x);
  std::vector<double> out(static_cast<std::size_t>(y.size()));
  for (Eigen::Index c = 0; c < y.size(); ++c)
    out[static_cast<std::size_t>(c)] = y[c] / inputScale[c] + inputOffset[c];
  return out;
}

nlohmann::json NnCascade::toJson() const {
  nlohmann::json ns = nlohmann::json::array();
  for (std::size_t t = 0; t < nets.size(); ++t)
    ns.push_back({{"target", targets[t]}, {"network", nets[t].toJson()}});
  return {{"format", "skinstudio-nn-model"},
          {"version", kFormatVersion},
          {"software_version", SKIN_VERSION},
          {"input", nnInputName(input)},
          {"condition", condition},
          {"features", features},
          {"input_offset",
           std::vector<double>(inputOffset.data(), inputOffset.data() + inputOffset.size())},
          {"input_scale",
           std::vector<double>(inputScale.data(), inputScale.data() + inputScale.size())},
          {"box", box},
          {"networks", ns},
          {"albedo", albedo.toJson()},
          {"hashes", hashes},
          {"training", training}};
}

NnCascade NnCascade::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("format") || j["format"] != "skinstudio-nn-model")
    fail(where, ": not a skinstudio network model (key 'format')");
  if (!j.contains("version") || j["version"] != kFormatVersion)
    fail(where, ": model version ", j.value("version", nlohmann::json()).dump(), " is not ",
         kFormatVersion);
  NnCascade c;
  try {
    c.input = parseNnInput(j.at("input").get<std::string>());
    c.condition = j.at("condition").get<std::string>();
    c.features = j.at("features").get<std::vector<std::string>>();
    const auto off = j.at("input_offset").get<std::vector<double>>();
    const auto sc = j.at("input_scale").get<std::vector<double>>();
    if (static_cast<int>(off.size()) != c.fixedInputs() || off.size() != sc.size())
      fail(where, ": 'input_offset' and 'input_scale' must have ", c.fixedInputs(), " values");
    c.inputOffset =
        Eigen::Map<const Eigen::VectorXd>(off.data(), static_cast<Eigen::Index>(off.size()));
    c.inputScale =
        Eigen::Map<const Eigen::VectorXd>(sc.data(), static_cast<Eigen::Index>(sc.size()));
    c.box = j.at("box").get<std::array<double, 8>>();
    for (const auto& n : j.at("networks")) {
      c.targets.push_back(n.at("target").get<std::string>());
      if (c.targets.back() != "Cm" && c.targets.back() != "betam" && c.targets.back() != "Ch" &&
          c.targets.back() != "Che")
        fail(where, ": network target '", c.targets.back(), "' is not Cm, betam, Ch or Che");
      c.nets.push_back(Mlp::fromJson(n.at("network"), where + ": network " + c.targets.back()));
      if (c.nets.back().inputs() != c.fixedInputs() + static_cast<int>(c.nets.size()) - 1 ||
          c.nets.back().outputs() != 1)
        fail(where, ": network ", c.targets.back(), " does not fit its place in the cascade");
    }
    // The targets are exactly the sequence the input implies.
    const std::vector<std::string> expected =
        c.input == NnInput::Antera ? std::vector<std::string>{"betam", "Che"}
                                   : std::vector<std::string>{"Cm", "betam", "Che", "Ch"};
    if (c.targets != expected)
      fail(where, ": the networks' targets are not the ", nnInputName(c.input), " cascade's");
    const std::size_t dims = c.input == NnInput::BroadbandBlue ? 4 : 3;
    if (c.features.size() != dims)
      fail(where, ": a ", nnInputName(c.input), " model has ", dims, " features, this one ",
           c.features.size());
    if ((c.input == NnInput::BroadbandBlue) != (c.condition == "led-sphere") &&
        c.input != NnInput::Broadband)
      fail(where, ": condition '", c.condition, "' does not fit the ", nnInputName(c.input),
           " input");
    for (Eigen::Index r = 0; r < c.inputScale.size(); ++r)
      if (!std::isfinite(c.inputOffset[r]) || !std::isfinite(c.inputScale[r]) ||
          c.inputScale[r] == 0)
        fail(where, ": 'input_offset' / 'input_scale' [", r,
             "] must be finite, the scale non-zero");
    for (int k = 0; k < 4; ++k)
      if (!(c.box[static_cast<std::size_t>(2 * k)] < c.box[static_cast<std::size_t>(2 * k + 1)]))
        fail(where, ": 'box' pair ", k, " must have low < high");
    if (!j.at("hashes").is_object() ||
        !j["hashes"].value("model_config", nlohmann::json()).is_string() ||
        !j["hashes"].value("rig", nlohmann::json()).is_string())
      fail(where, ": 'hashes' must hold the model_config and rig hashes");
    if (j.contains("training") && !j["training"].is_object())
      fail(where, ": 'training' must be an object");
    c.albedo = Mlp::fromJson(j.at("albedo"), where + ": albedo network");
    if (c.albedo.inputs() != 4 || c.albedo.outputs() != static_cast<int>(c.features.size()))
      fail(where, ": the albedo network must map 4 parameters to ", c.features.size(), " features");
    c.hashes = j.at("hashes");
    c.training = j.value("training", nlohmann::json::object());
  } catch (const nlohmann::json::exception& e) {
    fail(where, ": malformed model (", e.what(), ")");
  }
  if (c.targets.empty()) fail(where, ": the model holds no networks");
  return c;
}

void NnCascade::save(const std::filesystem::path& path) const {
  writeFileAtomic(path, jsonText(toJson()) + "\n");
}

NnCascade NnCascade::load(const std::filesystem::path& path) {
  const nlohmann::json j = readJsonFile(path, kMaxBinaryFileBytes);
  NnCascade c = interpretJson(path.string(), [&] { return fromJson(j, path.string()); });
  c.source = path.string();
  return c;
}

void NnCascade::requireCompatible(const SkinModel& model, const RigProfile& rig,
                                  const std::string& where) const {
  if (hashes.value("model_config", "") != model.config().hash())
    fail(where, ": trained for model configuration ", hashes.value("model_config", "?"),
         ", this run uses ", model.config().hash());
  if (hashes.value("rig", "") != rig.hash())
    fail(where, ": trained for rig profile ", hashes.value("rig", "?"), ", this run uses ",
         rig.hash(), " (retrain with this rig: skinstudio nn train --rig ...)");
}

}  // namespace skin
