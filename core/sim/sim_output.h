#pragma once
// What the simulator writes: simulation folders (shots, ground truth, manifest) and chart
// series for the response calibration.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rig/rig_profile.h"
#include "core/sim/simulate.h"

namespace skin {

// Writes the shots (in the scene's format), the ground truth `truth.exr` (a parameter-map
// bundle) and `manifest.json` (version, files with SHA-256, the scene, seeds, counters, chart
// placement, how to fit the shots) into a new folder `dir`: built as a temporary sibling and
// renamed, so a failure leaves nothing; an existing `dir` is an error (captures are never
// overwritten). Returns the manifest.
nlohmann::json writeSimulation(const std::filesystem::path& dir, const Scene& scene,
                               const SimResult& result);

// The file extension and pixel format of the scene camera's `format`.
std::string shotExtension(const SceneCamera& camera);
PixelFormat shotPixelFormat(const SceneCamera& camera);

// A chart series for the response calibration (paper Appendix A): the ColorChecker filling the
// frame under each LED alone at each drive level, at one exposure (the scene camera's
// exposure_light, W57 at full drive when empty), through the scene's optics and sensor effects.
// `alpha` is each LED's true relative intensity (radiance per unit drive; 1 when absent). Writes
// the shots and `manifest.json` (format skinstudio-chart-series: shots with LED, drive level and
// SHA-256, the scene, the true γ and α) into the new folder `dir`. Returns the manifest.
struct ChartSeriesSpec {
  Scene scene;  // rig, camera, effects (only defocus, vignetting, noise, clipping, response and
                // quantisation act on a chart), noise seed
  int width = 480, height = 320;
  std::vector<std::string> leds{kLedNames.begin(), kLedNames.end()};
  std::vector<double> intensities = {1.0, 0.5, 0.25};
  std::map<std::string, double> alpha;

  // Throws skin::Error naming the field and its value: the size (16..16384 each side), no LEDs
  // or one the rig does not have, no drive levels or one outside (0, 1], an alpha naming no LED
  // or not positive, and the scene's own check.
  void check() const;
};
nlohmann::json writeChartSeries(const std::filesystem::path& dir, const ChartSeriesSpec& spec,
                                const SkinModel& model, const JobContext& ctx = {});

}  // namespace skin
