#pragma once
// The rig calibrations as the user runs them (paper Appendix A and C; docs/calibration.md), once
// for both front ends: `calibrate response|metamer|illuminant` and the Calibration workspace
// gather options, call one of these and present the result they return. Each reads its inputs,
// runs the fit, records what it was computed from and writes its outputs (when asked).
#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/calib/chart.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "core/calib/response.h"
#include "core/jobs/job.h"
#include "core/rig/rig_profile.h"

namespace skin::workflows {

// A provenance record's inputs (provenanceEntry, core/calib/calibration.h): [{"file", "sha256"}]
// in the order given, hashed now through hashedInputs; empty paths are skipped.
nlohmann::json provenanceInputs(const std::vector<std::string>& paths);

// The chart in a photograph: placed by `corners`, else found by mcc, and sampled. `image`, when
// given, receives the photograph (the Calibration workspace shows it).
ChartSample sampleChartPhoto(const std::filesystem::path& photo,
                             const std::optional<std::array<double, 8>>& corners,
                             const ChartOptions& options, Image* image = nullptr);

// --- response: chart series → the rig profile's γ and LED intensities --------------------------

struct CalibrateResponseOptions {
  std::string shots;  // the chart series: a folder with manifest.json, or the manifest
  std::optional<std::array<double, 8>> corners;  // the chart placed by hand (else mcc)
  ChartOptions chart;                            // its saturation level is the fit's full scale
  ResponseOptions response;                      // fullScale is taken from `chart`
  std::optional<std::string> rigFile;            // the rig profile file read, recorded as an input
  std::string output;                            // the rig profile to write; empty: not written
  // Throws skin::Error naming the field: no series, a bad chart or response option.
  void check() const;
};

struct CalibrateResponseResult {
  ResponseFit fit;
  RigProfile rig;  // the input profile with γ, the intensities and a provenance record
  std::string output;
  // The fit's figures, "output" and "rig_sha256" (what `calibrate response --json` prints).
  nlohmann::json toJson() const;
};

// LED intensities share one reference (W57 = 1): a series without W57 joins the profile's
// earlier values through its own reference LED, or is refused.
CalibrateResponseResult calibrateResponse(const RigProfile& rig,
                                          const CalibrateResponseOptions& options,
                                          const JobContext& ctx = {});

// --- metamer: the rig's D65 metamer and the Fig. 19 ranking -------------------------------------

struct CalibrateMetamerOptions {
  MetamerOptions metamer;
  bool rankSubsets = true;  // also fit the RGBW subsets of Fig. 19 (four more fits)
  std::optional<std::string> rigFile;
  std::string output;  // the rig profile to write; empty: not written
  void check() const;  // metamer.check()
};

struct CalibrateMetamerResult {
  MetamerResult metamer;
  std::vector<MetamerResult> ranking;  // best first; empty unless rankSubsets
  RigProfile rig;  // with metamer_weights, broadband d65-metamer, blue_mix_delta, provenance
  std::string output;
  nlohmann::json toJson() const;  // the fit, "ranking", "output", "rig_sha256"
};

CalibrateMetamerResult calibrateMetamer(const RigProfile& rig,
                                        const CalibrateMetamerOptions& options,
                                        const JobContext& ctx = {});

// --- illuminant: the light of one chart photograph ----------------------------------------------

struct CalibrateIlluminantOptions {
  std::string chart;  // a chart photograph, or patch values (.csv, as `chart detect -o` writes)
  // The patches already sampled from `chart` (the Calibration workspace detects them to show
  // them); when set, `chart` only names them.
  std::optional<ChartSample> sample;
  std::optional<std::array<double, 8>> corners;
  ChartOptions chartOptions;
  // "luther" (colorimetric, unknown M), "rig" (the rig profile's camera and its response γ), or
  // a camera name or file (taken as linear unless `gamma` is given).
  std::string camera = "luther";
  std::optional<Vec3> gamma;
  IlluminantOptions illuminant;  // its camera and gamma are set from the two above
  // Score against this spectrum: a name, a file, or "broadband" (the rig's broadband light).
  std::optional<std::string> truth;
  std::string output;  // the recovered spectrum (CSV); empty: not written
  // Write the rig profile with the recovered light as its Antera illuminant (needs `output`).
  std::optional<std::string> writeRig;
  std::optional<std::string> rigFile;
  void check() const;
};

struct CalibrateIlluminantResult {
  IlluminantResult result;
  ChartSample chart;
  double seconds = 0;  // the recovery's wall time
  std::optional<IlluminantScore> score;
  std::optional<RigProfile> rig;  // written to writeRig
  std::string chartFile, output, truth, writeRig;
  nlohmann::json toJson() const;  // what `calibrate illuminant --json` prints
};

// Throws skin::Error when the chart has saturated patches (recovery needs an unclipped chart).
CalibrateIlluminantResult calibrateIlluminant(const RigProfile& rig,
                                              const CalibrateIlluminantOptions& options,
                                              const JobContext& ctx = {});

}  // namespace skin::workflows
