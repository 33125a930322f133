#pragma once
// The capture simulator: renders a scene's shots spectrally (reflectance × light × camera CSS on
// the working grid) and applies exactly the effects the scene lists, in physical order. The
// counters say what was computed, so tests can check that an absent effect cost nothing.
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/sim/scene.h"
#include "core/skin/skin_model.h"

namespace skin {

struct SimCounters {
  std::size_t spectralEvaluations = 0;    // reflectance spectra computed (pixels or LUT entries)
  std::map<std::string, int> effectsRun;  // effect name → shots it was applied to
  std::size_t effectBufferBytes = 0;      // memory the effects allocated beyond the shots
};

struct SimShot {
  std::string name;  // "broadband", "blue-mix", or "shot"
  Image image;       // values relative to full scale (1 = saturation)
  std::size_t clippedPixels = 0;
};

struct SimResult {
  std::vector<SimShot> shots;
  MapBundle truth;  // the subject's maps (mask 0 where the chart covers the skin)
  SimCounters counters;
  nlohmann::json chart = nullptr;      // where the ColorChecker was placed, when it was
  nlohmann::json chartShot = nullptr;  // the chart shot's placement, when the scene asked for one
};

// The lights a scene's `lighting` names, as (shot name, spectrum on the model's grid).
std::vector<std::pair<std::string, Spectrum>> sceneLights(const Scene& scene,
                                                          const WavelengthGrid& grid);

// The scene's shots of a given subject (the scene's subject spec and chart shot are not used).
SimResult simulate(const Scene& scene, const SkinModel& model, const MapBundle& subject,
                   const JobContext& ctx = {});
// The scene's subject, shots, and its chart shot when it asks for one.
SimResult simulate(const Scene& scene, const SkinModel& model, const JobContext& ctx = {});

}  // namespace skin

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
  std::vector<std::string> leds = {"W27", "W40", "W57", "Red", "Green", "Blue"};
  std::vector<double> intensities = {1.0, 0.5, 0.25};
  std::map<std::string, double> alpha;
};
nlohmann::json writeChartSeries(const std::filesystem::path& dir, const ChartSeriesSpec& spec,
                                const SkinModel& model, const JobContext& ctx = {});

}  // namespace skin
