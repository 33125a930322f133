#pragma once
// `nn train` (paper §6; docs/nn.md), below the front ends: the noise model from the options or a
// chart photograph, the condition's LUT, the cascade's training and its model file.
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/jobs/job.h"
#include "core/lut/lut.h"
#include "core/nn/cascade.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin::workflows {

struct NnTrainWorkflowOptions {
  NnTrainOptions train;
  // Broadband input: photographs or albedo under this light (nnLutCondition).
  std::optional<std::string> illuminant;
  // The noise: estimated from this linear chart photograph; else train.noise, recorded as
  // "given" when noiseGiven, as the simulator's "default camera" otherwise.
  std::optional<std::string> noiseChart;
  bool noiseGiven = false;
  std::string output;  // the model file (.skinnn); empty: not written
  void check() const;  // train.check()
};

// The LUT of a condition, and where it came from (recorded in the model's training report).
using LutSource = std::function<Lut(const std::string& condition, nlohmann::json& provenance)>;

struct NnTrainWorkflowResult {
  NnCascade cascade;
  double seconds = 0;  // the training's wall time
  std::string output, sha256;
  nlohmann::json toJson() const;  // nnSummary, "seconds", "output", "sha256"
};

NnTrainWorkflowResult trainNn(const SkinModel& model, const RigProfile& rig, const LutSource& lut,
                              const NnTrainWorkflowOptions& options, const JobContext& ctx = {});

// What a model file holds (`nn info`, `nn train`): input, condition, networks, noise, hashes.
nlohmann::json nnSummary(const NnCascade& cascade);

}  // namespace skin::workflows
