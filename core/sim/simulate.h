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

// What a simulation computed. Each counter is moved by the code that does the work (the LUT
// and pixel loops, the tabulated model's construction, the blur, the noise draw, each effect's
// loop), never by the loop that decides what to run, so an absent effect shows as zero.
struct SimCounters {
  std::size_t spectralEvaluations = 0;    // reflectance spectra computed (pixels or LUT entries)
  std::size_t tabulatedModels = 0;        // tabulated skin models built (0 or 1 per simulation)
  std::size_t blurs = 0;                  // image convolutions (sss, defocus)
  std::size_t noiseDraws = 0;             // random variates the noise effect drew
  std::map<std::string, int> effectsRun;  // effect name → shots it was applied to
  std::map<std::string, std::size_t> effectPixels;  // effect name → pixels written, all shots
  std::size_t chartShotPixels = 0;    // pixels of the chart shot's ColorChecker (not an effect)
  std::size_t effectBufferBytes = 0;  // memory the effects allocated beyond the shots

  void add(const SimCounters& other);
  nlohmann::json toJson() const;  // the manifest's `counters` (docs/formats.md)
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
  // Wall seconds per stage ("subject", "radiance", each listed effect, "chart_shot"), for the
  // bench; not written to the manifest, which stays the same for the same scene.
  std::map<std::string, double> stageSeconds;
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
