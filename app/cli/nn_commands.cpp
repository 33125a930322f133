// skinstudio nn train | nn info: the neural cascade of the paper's §6 (docs/nn.md).
#include <chrono>
#include <cmath>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/calib/chart.h"
#include "core/nn/cascade.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin::cli {
namespace {

nlohmann::json summary(const NnCascade& c) {
  nlohmann::json nets = nlohmann::json::array();
  for (const auto& r : c.training.value("networks", nlohmann::json::array()))
    nets.push_back({{"target", r.value("target", "")},
                    {"sizes", r.value("sizes", nlohmann::json::array())},
                    {"epochs", r.value("epochs", 0)},
                    {"effective_parameters", r.value("effective_parameters", nlohmann::json())},
                    {"parameters", r.value("parameters", 0)},
                    {"validation_rmse", r.value("validation_rmse", 0.0)},
                    {"seconds", r.value("seconds", 0.0)},
                    {"stop", r.value("stop", "")}});
  return {{"input", nnInputName(c.input)},
          {"condition", c.condition},
          {"features", c.features},
          {"targets", c.targets},
          {"networks", nets},
          {"samples", c.training.value("samples", 0)},
          {"noise", c.training.value("noise", nlohmann::json::object())},
          {"hashes", c.hashes}};
}

nlohmann::json runTrain(const Args& a) {
  a.requireSafeOutput({"rig", "config", "lut", "noise-chart"});
  const SkinModel model = modelOf(a);
  const RigProfile rig = rigProfileOf(a);
  NnTrainOptions o;
  o.input = parseNnInput(a.value("input"));
  std::optional<std::string> illuminant;
  if (auto il = a.get("illuminant")) illuminant = *il;
  o.samples = static_cast<std::size_t>(a.wholeNumber("samples", 50, 1e7));
  o.hiddenDivisor = a.number("k");
  if (!(o.hiddenDivisor > 0)) throw UsageError("--k: expected a positive number");
  if (auto h = a.get("hidden")) {
    const auto v = parseNumberList(*h, ',', 2, "--hidden");
    if (!(v[0] >= 1 && v[1] >= 1 && v[0] == std::floor(v[0]) && v[1] == std::floor(v[1])))
      throw UsageError("--hidden: expected two whole numbers >= 1");
    o.hidden = std::pair<int, int>(static_cast<int>(v[0]), static_cast<int>(v[1]));
  }
  o.train.method = a.value("trainer");
  if (o.train.method != "lm-br" && o.train.method != "adamw")
    throw UsageError("--trainer: expected lm-br or adamw");
  o.train.epochs = static_cast<int>(a.wholeNumber("epochs", 1, 1e6));
  o.train.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  nlohmann::json noiseSource = "default camera";
  if (auto chart = a.get("noise-chart")) {
    o.noise = estimateNoise(detectChart(readImage(*chart), {}, *chart), *chart);
    noiseSource = {{"chart", *chart}, {"sha256", sha256File(*chart)}};
  } else if (auto n = a.get("noise")) {
    const auto v = parseNumberList(*n, ',', 2, "--noise");
    if (!(v[0] >= 0 && v[1] >= 0)) throw UsageError("--noise: expected a,b >= 0");
    o.noise = {v[0], v[1]};
    noiseSource = "given";
  }
  nlohmann::json lutInfo;
  const Lut lut = lutFor(a, model, rig, nnLutCondition(o.input, illuminant, rig), lutInfo);
  TerminalProgress progress;
  JobContext ctx;
  ctx.progress = progress.callback();
  const auto t0 = std::chrono::steady_clock::now();
  NnCascade c = trainCascade(model, rig, lut, o, ctx);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  c.training["noise_source"] = noiseSource;
  c.training["lut_source"] = lutInfo;
  c.training["seconds"] = seconds;
  c.save(a.value("output"));
  nlohmann::json out = summary(c);
  out["seconds"] = seconds;
  out["output"] = a.value("output");
  out["sha256"] = sha256File(a.value("output"));
  return out;
}

nlohmann::json runInfo(const Args& a) {
  const std::string file = a.positional().at(0);
  nlohmann::json out = summary(NnCascade::load(file));
  out["file"] = file;
  out["sha256"] = sha256File(file);
  return out;
}

std::string text(const nlohmann::json& r) {
  std::ostringstream o;
  o << nnInputName(parseNnInput(r["input"].get<std::string>())) << " cascade on condition "
    << r["condition"].get<std::string>() << ", " << r["samples"].get<std::size_t>()
    << " training samples\n";
  for (const auto& n : r["networks"]) {
    std::string sizes;
    for (const auto& s : n["sizes"])
      sizes += (sizes.empty() ? "" : "-") + std::to_string(s.get<int>());
    o << "  " << n["target"].get<std::string>() << ": " << sizes << ", " << n["epochs"].get<int>()
      << " epochs, "
      << (n["effective_parameters"].is_number()
              ? formatNumber(n["effective_parameters"].get<double>(), 3) + " of "
              : std::string())
      << n["parameters"].get<int>()
      << (n["effective_parameters"].is_number() ? " parameters effective" : " parameters")
      << ", validation RMSE " << formatNumber(n["validation_rmse"].get<double>(), 3) << " ("
      << n["stop"].get<std::string>() << ")\n";
  }
  if (r.contains("seconds"))
    o << "trained in " << formatNumber(r["seconds"].get<double>(), 3) << " s\n";
  if (r.contains("output")) o << "wrote " << r["output"].get<std::string>() << "\n";
  return o.str();
}

}  // namespace

std::vector<Command> nnCommands() {
  std::vector<Command> out;
  out.push_back(
      {{"nn", "train"},
       "train the neural cascade (paper section 6) on the condition's LUT",
       "",
       "Cm, then betam, Che and Ch, each network seeing the features and the earlier "
       "estimates, plus the albedo network; two tanh hidden layers sized by Huang's bounds "
       "divided by --k; Levenberg-Marquardt with Bayesian regularisation (lm-br) or AdamW, "
       "stopping early on a validation split. Samples are interpolated from the LUT with "
       "Poisson-Gaussian noise in linear camera space (--noise a,b or from a chart photo).",
       {{"input", "broadband|broadband+blue|antera", "what the network sees", "broadband+blue"},
        {"illuminant", "NAME|FILE", "broadband input: photographs or albedo under this light", ""},
        {"samples", "N", "training samples", "20000"},
        {"k", "K", "hidden-size divisor of Huang's bounds", "100"},
        {"hidden", "H1,H2", "explicit hidden sizes instead of Huang / k", ""},
        {"trainer", "lm-br|adamw", "training method", "lm-br"},
        {"epochs", "N", "most epochs per network", "300"},
        {"noise", "a,b",
         "noise variance a*mu + b, mu relative to the white (default: the simulator camera, "
         "6.25e-5,3.5e-8)",
         ""},
        {"noise-chart", "IMG", "estimate the noise from a linear chart photograph (EXR, RAW)", ""},
        {"seed", "N", "sampling, split and initial weights", "1"},
        {"lut", "FILE", "LUT file (default: the cached LUT for the condition)", ""},
        kRig,
        kConfig,
        {"output", "FILE", "the model file (.skinnn)", "", 'o'}},
       0,
       0,
       runTrain,
       text});
  out.push_back({{"nn", "info"},
                 "what a model file holds: input, networks, training report, hashes",
                 "FILE",
                 "",
                 {},
                 1,
                 1,
                 runInfo,
                 text});
  return out;
}

}  // namespace skin::cli
