#pragma once
// Fit photographs → parameter-map bundle with provenance (paper §4.3): the one fit that the CLI's
// `fit`, the Fit workspace and the Capture workspace's "Fit every view" run. It reads the inputs,
// finds the LUT for the fit's condition, prepares the search, fits, hashes what it read and
// writes the bundle.
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/fit/fit.h"
#include "core/jobs/job.h"
#include "core/workflows/shot_metadata.h"

namespace skin::workflows {

// A LUT with where it came from, as the bundle records it under lut.source.
struct LutWithSource {
  std::shared_ptr<const Lut> lut;
  nlohmann::json source;  // {"file", "sha256"} | {"file", "cached": true} | what the caller knows
};

// The LUT for a condition: `file` (loaded, checked against the model and the condition), or the
// user's LUT cache (cachedLut with these bins: read, or built and kept; `log` gets its
// messages). The LUT is created non-const and owned by the result alone, so a caller may move
// it out.
LutWithSource lutForCondition(const std::optional<std::string>& file, const SkinModel& model,
                              const RigProfile& rig, const std::string& condition,
                              const JobContext& ctx = {},
                              const std::function<void(const std::string&)>& log = {},
                              const std::array<int, 4>& bins = kDefaultLutBins);

struct FitPhotographsOptions {
  std::string broadband;               // broadband shot, photograph or albedo map
  std::optional<std::string> blueMix;  // broadband+blue shot: read in joint mode only
  std::optional<std::string> mask;     // pixels below 0.5 are not fitted
  std::optional<std::string> network;  // the trained cascade (.skinnn), method nn only
  std::optional<std::string> rigFile;  // rig profile (a choice: see `chosen`); none: see there
  std::optional<std::string> config;   // model configuration; none: the shipped default
  // A LUT file, checked against the model and the fit's condition; none: lutProvider, else the
  // user's LUT cache (cachedLut: read, or built and kept).
  std::optional<std::string> lutFile;
  std::optional<std::string> output;  // the bundle to write (atomically); none: not written
  FitOptions fit;

  // Already loaded, used instead of rigFile / config (the GUI's session keeps them); owned by
  // the caller, alive for the call.
  const SkinModel* model = nullptr;
  const RigProfile* rig = nullptr;
  // The LUT for a condition when there is no lutFile (the GUI's in-memory cache).
  std::function<LutWithSource(const std::string& condition, const JobContext&)> lutProvider;
  // The search over that LUT for these options, unless fit.prepared is set (fitImages checks it
  // against the LUT); none: cachedLutSearch (the kd-tree kept in the LUT cache folder).
  std::function<std::shared_ptr<const PreparedLutSearch>(const std::shared_ptr<const Lut>&,
                                                         const FitOptions&, const JobContext&)>
      searchProvider;
  std::string preset;  // the quality preset the LUT was chosen by (recorded when not empty)
  std::function<void(const std::string&)> log;  // the caches' messages

  // The white level, the input encoding and the rig come from the broadband shot's own metadata
  // (readShotMetadata, then its header: core/workflows/shot_metadata.h) unless the caller chose
  // them: a chosen value (a command-line option given, a field the user set; rigFile counts as a
  // chosen rig) is used as it is, and where the metadata says otherwise `warn` is told before the
  // fit runs (SettingConflict::message with `optionPrefix`), as it is of the metadata's notes.
  // Neither chosen nor in the metadata: fit.pixels' values and the shipped rig (or `rig`), recorded
  // as "default". lutProvider and searchProvider serve `rig`: a fit with the metadata's rig,
  // another one, finds its LUT in the user's LUT cache.
  struct Chosen {
    bool whiteLevel = false, encoding = false, rig = false;
  } chosen;
  bool useShotMetadata = true;
  std::string chosenSource = "given";  // how a chosen value's source is recorded ("command line")
  std::string optionPrefix;            // before the options' names in warnings ("--")
  std::function<void(const std::string&)> warn;

  // Throws skin::Error naming the option and its value: fit.check(), a broadband shot, a blue-mix
  // shot in joint mode, a network file exactly for method nn.
  void check() const;
};

struct FitPhotographsResult {
  MapBundle maps;  // with inputs_sha256, lut.source and (when given) preset in its metadata
  FitStats stats;
  std::size_t pixels = 0;  // of the broadband shot
  nlohmann::json lutSource;
  // The search: how long preparing it took, and whether its kd-tree came from the cache.
  double searchSeconds = 0;
  bool searchTreeFromCache = false;
  bool searchTree = false;  // a kd-tree was used (not brute force, not nn)
  // What the fit decoded with and where each came from, as the bundle records it under
  // "settings": {"white_level" | "input_encoding" | "rig": {"value", "source"}} (the rig's value:
  // {"name", "sha256", "gamma"}).
  nlohmann::json settings;
  std::vector<std::string> warnings;  // as `warn` was told
};

// check(), then: the shots' metadata, model and rig, network (checked before a LUT is built for
// nothing), images, LUT, search, fitImages, input hashes (core/workflows/inputs.h), metadata,
// output. Progress: the LUT 0-0.3, the search tree 0.3-0.4, the fit 0.4-1.
FitPhotographsResult fitPhotographs(const FitPhotographsOptions& options,
                                    const JobContext& ctx = {});

}  // namespace skin::workflows
