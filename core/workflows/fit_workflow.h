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

#include "core/fit/fit.h"
#include "core/jobs/job.h"

namespace skin::workflows {

// A LUT with where it came from, as the bundle records it under lut.source.
struct LutWithSource {
  std::shared_ptr<const Lut> lut;
  nlohmann::json source;  // {"file", "sha256"} | {"file", "cached": true} | what the caller knows
};

// The LUT for a condition: `file` (loaded, checked against the model and the condition), or the
// user's LUT cache (cachedLut: read, or built and kept; `log` gets its messages). The LUT is
// created non-const and owned by the result alone, so a caller may move it out.
LutWithSource lutForCondition(const std::optional<std::string>& file, const SkinModel& model,
                              const RigProfile& rig, const std::string& condition,
                              const JobContext& ctx = {},
                              const std::function<void(const std::string&)>& log = {});

struct FitPhotographsOptions {
  std::string broadband;               // broadband shot, photograph or albedo map
  std::optional<std::string> blueMix;  // broadband+blue shot: read in joint mode only
  std::optional<std::string> mask;     // pixels below 0.5 are not fitted
  std::optional<std::string> network;  // the trained cascade (.skinnn), method nn only
  std::optional<std::string> rigFile;  // rig profile; none: the shipped default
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
};

// check(), then: model and rig, network (checked before a LUT is built for nothing), images, LUT,
// search, fitImages, input hashes (core/workflows/inputs.h), metadata, output. Progress: the LUT
// 0-0.3, the search tree 0.3-0.4, the fit 0.4-1.
FitPhotographsResult fitPhotographs(const FitPhotographsOptions& options,
                                    const JobContext& ctx = {});

}  // namespace skin::workflows
