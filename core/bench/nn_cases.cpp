// Bench: what the neural cascade (paper §6) costs and buys: against LUT search and LUT search
// with refinement on a held-out subject, hidden size against accuracy and training time, and
// inference time on a 2048² map.
#include <cmath>
#include <random>

#include "core/bench/bench.h"
#include "core/bench/fit_pairs.h"
#include "core/fit/accuracy.h"
#include "core/fit/fit.h"
#include "core/nn/cascade.h"
#include "core/sim/capture.h"

namespace skin::bench {
namespace {

struct Setup {
  SkinModel model;
  RigProfile rig;
  Lut lut;
  MapBundle truth;
  CapturePair pair;
  Spectrum w27;
};

Setup setup(const Options& opt, int w) {
  Setup s{SkinModel(), RigProfile(), {}, syntheticFitSubject(w), {}, {}};
  if (opt.log) opt.log("nn: the LED-sphere LUT (cached)");
  s.lut = cachedLut(s.model, makeLutCondition("led-sphere", s.rig, s.model.grid()), {});
  s.pair = renderCapturePair(s.model, s.rig, s.truth, 0.7);
  s.w27 = s.rig.ledSpectrum("W27", s.model.grid());
  return s;
}

nlohmann::json accuracy(const Setup& s, const FitResult& r) {
  nlohmann::json acc = parameterErrors(r.maps, s.truth);
  acc["reconstruction_w27_delta_e00"] = reconstructionError(s.model, r.maps, s.truth, s.w27);
  acc["residual_delta_e00_median"] = r.stats.residualMedian;
  return acc;
}

std::vector<Result> compare(const Options& opt) {
  const int w = opt.quick ? 64 : 256;
  const Setup s = setup(opt, w);
  const CapturePair noisy = withCameraNoise(s.pair, 0.7, NoiseModel{});
  std::vector<Result> out;
  FitOptions base;
  base.pixels.whiteLevel = 0.7;
  // Each fit's time is the median of timedRuns(opt) fits (no warm-up: the LUT is loaded, and a
  // refinement fit takes seconds).
  const int runs = timedRuns(opt);
  auto run = [&](const FitOptions& o, const CapturePair& pair, nlohmann::json params,
                 nlohmann::json extra) {
    FitResult r;
    const double t = medianSeconds(
        runs,
        [&] { r = fitImages(s.model, s.rig, s.lut, pair.broadband, &pair.blueMix, nullptr, o); },
        false);
    params["image"] = {w, w};
    params["input_noise"] = &pair == &noisy ? "camera" : "none";
    extra["runs"] = runs;
    out.push_back({"nn.compare", params, accuracy(s, r), t, extra});
  };
  for (const CapturePair* pair : {&s.pair, &noisy})
    for (FitMethod method : {FitMethod::Lut, FitMethod::LutRefine}) {
      if (opt.log) opt.log(std::string("nn.compare: ") + std::string(fitMethodName(method)));
      FitOptions o = base;
      o.method = method;
      run(o, *pair, {{"method", fitMethodName(method)}}, nlohmann::json::object());
    }
  struct Variant {
    std::optional<std::pair<int, int>> hidden;
    bool noise;
  };
  std::vector<Variant> variants = {
      {std::nullopt, true}, {std::nullopt, false}, {std::pair<int, int>(12, 6), true}};
  if (opt.quick) variants.resize(1);
  for (const auto& v : variants) {
    NnTrainOptions to;
    to.samples = opt.quick ? 4000 : 20000;
    to.train.epochs = opt.quick ? 40 : 300;
    to.hidden = v.hidden;
    if (!v.noise) to.noise = {0, 0};
    if (opt.log) opt.log("nn.compare: training");
    NnCascade c;
    const double train = wallSeconds([&] { c = trainCascade(s.model, s.rig, s.lut, to); });
    FitOptions o = base;
    o.method = FitMethod::Nn;
    o.network = std::make_shared<const NnCascade>(c);
    nlohmann::json sizes = nlohmann::json::array();
    for (const auto& n : c.nets) sizes.push_back(n.sizes());
    nlohmann::json params = {
        {"method", "nn"}, {"samples", to.samples}, {"training_noise", v.noise ? "camera" : "none"}};
    if (v.hidden)
      params["hidden"] = {v.hidden->first, v.hidden->second};
    else
      params["k"] = to.hiddenDivisor;
    // Training is one measurement (seconds to minutes; a second run would train the same
    // network again): training_runs says so.
    for (const CapturePair* pair : {&s.pair, &noisy})
      run(o, *pair, params, {{"training_seconds", train}, {"training_runs", 1}, {"sizes", sizes}});
  }
  return out;
}

// Hidden size against accuracy against training time (the user's knob: --k or --hidden).
std::vector<Result> hidden(const Options& opt) {
  const int w = opt.quick ? 64 : 128;
  const Setup s = setup(opt, w);
  std::vector<Result> out;
  struct Choice {
    std::string name;
    double k;
    std::optional<std::pair<int, int>> sizes;
    std::string trainer;
  };
  // lm-br's cost per epoch grows with the square of the parameter count (JᵀJ), AdamW's linearly.
  std::vector<Choice> choices = {{"k=100", 100, std::nullopt, "lm-br"},
                                 {"k=30", 30, std::nullopt, "lm-br"},
                                 {"12x6", 100, std::pair<int, int>(12, 6), "lm-br"},
                                 {"16x16", 100, std::pair<int, int>(16, 16), "adamw"}};
  if (opt.quick) choices.resize(2);
  for (const auto& ch : choices) {
    NnTrainOptions to;
    to.samples = opt.quick ? 3000 : 20000;
    to.train.epochs = opt.quick ? 30 : 300;
    to.hiddenDivisor = ch.k;
    to.hidden = ch.sizes;
    to.train.method = ch.trainer;
    if (opt.log) opt.log("nn.hidden: " + ch.name + " " + ch.trainer);
    NnCascade c;
    const double train = wallSeconds([&] { c = trainCascade(s.model, s.rig, s.lut, to); });
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    o.method = FitMethod::Nn;
    o.network = std::make_shared<const NnCascade>(c);
    const FitResult r =
        fitImages(s.model, s.rig, s.lut, s.pair.broadband, &s.pair.blueMix, nullptr, o);
    int params = 0;
    for (const auto& n : c.nets) params += n.parameterCount();
    out.push_back({"nn.hidden",
                   {{"hidden", ch.name}, {"trainer", ch.trainer}, {"samples", to.samples}},
                   accuracy(s, r),
                   train,
                   {{"parameters", params},
                    {"runs", 1},
                    {"note", "seconds is the training time, one training (seconds to minutes)"}}});
  }
  return out;
}

// Forward time of the cascade on a 2048² map's features (the fit's other passes excluded).
std::vector<Result> inference(const Options& opt) {
  const int w = opt.quick ? 512 : 2048;
  const Setup s = setup(opt, 32);
  NnTrainOptions to;
  to.samples = 2000;
  to.train.epochs = 20;
  const NnCascade c = trainCascade(s.model, s.rig, s.lut, to);
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(w);
  std::vector<double> in(n * 4);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> L(20, 80), ab(-5, 30), blue(0.05, 0.6);
  for (std::size_t i = 0; i < n; ++i) {
    in[4 * i] = L(rng);
    in[4 * i + 1] = ab(rng);
    in[4 * i + 2] = ab(rng);
    in[4 * i + 3] = blue(rng);
  }
  std::vector<SkinParameters> p;
  const int runs = timedRuns(opt);
  const double t = medianSeconds(runs, [&] { p = c.predict(in, n); });
  // float inference against the double forward pass on a sample of pixels.
  double worst = 0;
  for (std::size_t i = 0; i < n; i += n / 1000) {
    Eigen::VectorXd x(4);
    for (int r = 0; r < 4; ++r)
      x[r] = (in[4 * i + static_cast<std::size_t>(r)] - c.inputOffset[r]) * c.inputScale[r];
    const double y = c.nets[0].forward(x)[0];
    const double cm =
        std::pow(std::clamp(c.box[0] + (y + 1) / 2 * (c.box[1] - c.box[0]), c.box[0], c.box[1]), 3);
    worst = std::max(worst, std::abs(cm - p[i].cm) / cm);
  }
  int params = 0;
  for (const auto& net : c.nets) params += net.parameterCount();
  return {{"nn.inference",
           {{"image", {w, w}}, {"networks", c.nets.size()}, {"parameters", params}},
           {{"float_vs_double_cm_relative_error_max", worst}},
           t,
           {{"target_seconds", 0.5},
            {"pixels_per_second", static_cast<double>(n) / t},
            {"runs", runs}}}};
}

}  // namespace

std::vector<Case> nnCases() {
  return {
      {"nn.compare", "neural cascade vs LUT search vs LUT + refinement: MAE, ΔE00, time", compare},
      {"nn.hidden", "hidden size and trainer vs accuracy vs training time", hidden},
      {"nn.inference", "cascade forward time on a 2048² map (target 0.5 s)", inference}};
}

}  // namespace skin::bench
