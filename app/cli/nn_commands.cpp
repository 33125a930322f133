// skinstudio nn train | nn info: the neural cascade of the paper's §6 (docs/nn.md).
#include <cmath>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/nn/cascade.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"
#include "core/workflows/nn_workflow.h"

namespace skin::cli {
namespace {

// A list of numbers on the command line; a bad one is a usage error naming the option.
std::vector<double> numberList(const std::string& text, const char* what) {
  try {
    return parseNumberList(text, ',', 2, what);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

nlohmann::json runTrain(const Args& a) {
  a.requireSafeOutput({"rig", "config", "lut", "noise-chart"});
  const SkinModel model = modelOf(a);
  const RigProfile rig = rigProfileOf(a);
  workflows::NnTrainWorkflowOptions w;
  NnTrainOptions& o = w.train;
  o.input = parseNnInput(a.value("input"));
  w.illuminant = a.get("illuminant");
  o.samples = static_cast<std::size_t>(
      a.wholeNumber("samples", static_cast<double>(NnTrainOptions::kMinSamples), 1e7));
  o.hiddenDivisor = a.number("k");
  if (!(o.hiddenDivisor > 0)) throw UsageError("--k: expected a positive number");
  if (auto h = a.get("hidden")) {
    const auto v = numberList(*h, "--hidden");
    if (!(v[0] >= 1 && v[1] >= 1 && v[0] == std::floor(v[0]) && v[1] == std::floor(v[1])) ||
        v[0] > 1e6 || v[1] > 1e6)
      throw UsageError("--hidden: expected two whole numbers >= 1");
    o.hidden = std::pair<int, int>(static_cast<int>(v[0]), static_cast<int>(v[1]));
  }
  o.train.method = a.value("trainer");
  if (o.train.method != "lm-br" && o.train.method != "adamw")
    throw UsageError("--trainer: expected lm-br or adamw");
  o.train.epochs = static_cast<int>(a.wholeNumber("epochs", 1, 1e6));
  o.train.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  w.noiseChart = a.get("noise-chart");
  if (!w.noiseChart)
    if (auto n = a.get("noise")) {
      const auto v = numberList(*n, "--noise");
      if (!(v[0] >= 0 && v[1] >= 0)) throw UsageError("--noise: expected a,b >= 0");
      o.noise = {v[0], v[1]};
      w.noiseGiven = true;
    }
  w.output = a.value("output");
  CliJob job;
  const workflows::LutSource lut = [&](const std::string& condition, nlohmann::json& info) {
    return lutFor(a, model, rig, condition, info);
  };
  return workflows::trainNn(model, rig, lut, w, job.ctx).toJson();
}

nlohmann::json runInfo(const Args& a) {
  const std::string file = a.positional().at(0);
  nlohmann::json out = workflows::nnSummary(NnCascade::load(file));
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
  const NnTrainOptions kTrain;  // the defaults shown in --help
  const auto num = [](double v) { return formatNumber(v); };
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
       {{"input", "broadband|broadband+blue|antera", "what the network sees",
         std::string(nnInputName(kTrain.input))},
        {"illuminant", "NAME|FILE", "broadband input: photographs or albedo under this light", ""},
        {"samples", "N", "training samples", num(static_cast<double>(kTrain.samples))},
        {"k", "K", "hidden-size divisor of Huang's bounds", num(kTrain.hiddenDivisor)},
        {"hidden", "H1,H2", "explicit hidden sizes instead of Huang / k", ""},
        {"trainer", "lm-br|adamw", "training method", kTrain.train.method},
        {"epochs", "N", "most epochs per network", num(kTrain.train.epochs)},
        {"noise", "a,b",
         "noise variance a*mu + b, mu relative to the white (default: the simulator camera, " +
             formatNumber(kTrain.noise.a, 3) + "," + formatNumber(kTrain.noise.b, 2) + ")",
         ""},
        {"noise-chart", "IMG", "estimate the noise from a linear chart photograph (EXR, RAW)", ""},
        {"seed", "N", "sampling, split and initial weights",
         num(static_cast<double>(kTrain.train.seed))},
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
