#include "core/workflows/nn_workflow.h"

#include <chrono>

#include "core/calib/chart.h"
#include "core/io/image_io.h"
#include "core/util/sha256.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {

void NnTrainWorkflowOptions::check() const {
  train.check();
  if (noiseChart && noiseChart->empty()) fail("nn train: the noise chart's file name is empty");
}

NnTrainWorkflowResult trainNn(const SkinModel& model, const RigProfile& rig, const LutSource& lut,
                              const NnTrainWorkflowOptions& o, const JobContext& ctx) {
  o.check();
  NnTrainOptions train = o.train;
  nlohmann::json noiseSource = o.noiseGiven ? nlohmann::json("given") : "default camera";
  if (o.noiseChart) {
    const std::string& chart = *o.noiseChart;
    train.noise = estimateNoise(detectChart(readImage(chart), {}, chart), chart);
    const nlohmann::json hash = hashedInputs({chart});
    noiseSource = {{"chart", chart}, {"sha256", hash.at(chart)}};
  }
  nlohmann::json lutInfo;
  const Lut table = lut(nnLutCondition(train.input, o.illuminant, rig), lutInfo);
  const auto t0 = std::chrono::steady_clock::now();
  NnTrainWorkflowResult out;
  out.cascade = trainCascade(model, rig, table, train, ctx);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.cascade.training["noise_source"] = noiseSource;
  out.cascade.training["lut_source"] = lutInfo;
  out.cascade.training["seconds"] = out.seconds;
  out.output = o.output;
  if (!o.output.empty()) {
    out.cascade.save(o.output);
    out.sha256 = hashedInputs({o.output}).at(o.output);
  }
  return out;
}

nlohmann::json NnTrainWorkflowResult::toJson() const {
  nlohmann::json out = nnSummary(cascade);
  out["seconds"] = seconds;
  out["output"] = output;
  out["sha256"] = sha256;
  return out;
}

nlohmann::json nnSummary(const NnCascade& c) {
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

}  // namespace skin::workflows
