#pragma once
// Antera 3D export → parameter-map bundle (paper §5.1): the one import that the CLI's
// `antera import` and the Antera workspace run. It checks the options and the network, finds
// the LUT under the rig's Antera illuminant, imports (core/fit/antera), hashes what it read once
// and writes the bundle.
#include <functional>
#include <optional>
#include <string>

#include "core/fit/antera.h"
#include "core/workflows/fit_workflow.h"

namespace skin::workflows {

struct AnteraImportOptions {
  AnteraInputs inputs;
  AnteraMode mode = AnteraMode::Augmented;
  std::optional<std::string> network;  // an antera cascade (nn train --input antera)
  std::optional<std::string> rigFile;  // rig profile; none: the shipped default
  std::optional<std::string> config;   // model configuration; none: the shipped default
  std::optional<std::string> lutFile;  // else lutProvider, else the user's LUT cache
  std::optional<std::string> output;   // the bundle to write (atomically); none: not written
  const SkinModel* model = nullptr;    // already loaded, instead of config (the GUI's session)
  const RigProfile* rig = nullptr;     // already loaded, instead of rigFile
  std::function<LutWithSource(const std::string& condition, const JobContext&)> lutProvider;
  std::function<void(const std::string&)> log;  // the LUT cache's messages

  // inputs.check(); a network only in augmented mode. Throws skin::Error naming the field.
  void check() const;
};

struct AnteraImportResult {
  AnteraResult result;  // maps with inputs_sha256 and lut.source; the remap; the statistics
  nlohmann::json lutSource;
};

AnteraImportResult importAnteraExport(const AnteraImportOptions& options,
                                      const JobContext& ctx = {});

}  // namespace skin::workflows
