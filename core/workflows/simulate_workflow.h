#pragma once
// The simulator's workflows, once for the CLI's `simulate` commands and any other front end: a
// scene (a file, or one built from options such as `simulate capture-pair`) → its shots, ground
// truth and manifest in a new folder; a chart series for the response calibration.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/jobs/job.h"
#include "core/sim/sim_output.h"
#include "core/skin/model_config.h"

namespace skin::workflows {

struct SimulateOptions {
  // The scene: read from `scenePath` when set, else `scene`, validated as a scene file would be
  // (errors name `source` and the key).
  std::optional<std::string> scenePath;
  Scene scene;
  std::string source = "scene";
  std::string output;     // the new folder (must not exist)
  SkinModelConfig model;  // the skin model the subject is rendered with

  // Throws skin::Error naming the field: no output, an output that exists, and (without a
  // scene file) Scene::check().
  void check() const;
};

struct SimulateResult {
  Scene scene;  // as validated
  SimResult result;
  nlohmann::json manifest;  // as written into the folder
  std::string output;
  nlohmann::json toJson() const;  // the manifest with "output"
};

SimulateResult simulateWorkflow(const SimulateOptions& options, const JobContext& ctx = {});

struct ChartSeriesOptions {
  ChartSeriesSpec spec;  // its scene validated as a scene file would be ("chart-series options")
  std::string output;    // the new folder (must not exist)

  // Throws skin::Error naming the field: no output, an output that exists, and
  // ChartSeriesSpec::check().
  void check() const;
};

struct ChartSeriesResult {
  nlohmann::json manifest;
  std::string output;
  nlohmann::json toJson() const;  // the manifest with "output"
};

ChartSeriesResult chartSeriesWorkflow(const ChartSeriesOptions& options,
                                      const JobContext& ctx = {});

}  // namespace skin::workflows
