// What the simulator writes: simulation folders and chart series, each a new folder moved in
// whole (createFolderAtomic) with a manifest naming every file's SHA-256.
#include "core/sim/sim_output.h"

#include <cmath>
#include <set>

#include "core/sim/effects.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {

namespace {

// The fit decodes "camera" encoding with the rig profile's gamma and undoes no white balance.
nlohmann::json fitHint(const Scene& scene) {
  nlohmann::json hint = {
      {"white_level", scene.camera.whiteLevel}, {"input_encoding", "linear"}, {"fittable", true}};
  if (!scene.has(Effect::Response)) return hint;
  hint["input_encoding"] = "camera";
  const bool neutral = scene.camera.whiteBalance == Vec3(1, 1, 1);
  const bool rigGamma = (scene.camera.gamma - scene.rig.gamma).cwiseAbs().maxCoeff() < 1e-12;
  if (!neutral || !rigGamma) {
    hint["fittable"] = false;
    hint["why"] = !neutral ? "the response applied a white balance the fit does not undo"
                           : "the response gamma differs from the rig profile's, which the fit "
                             "uses to decode camera encoding";
  }
  return hint;
}

}  // namespace

std::string shotExtension(const SceneCamera& camera) {
  return camera.format == "tiff" ? "tif" : camera.format;
}

PixelFormat shotPixelFormat(const SceneCamera& camera) {
  return camera.format == "exr"                           ? PixelFormat::Float32
         : camera.format == "jpg"                         ? PixelFormat::UInt8
         : camera.format == "png" && camera.bitDepth <= 8 ? PixelFormat::UInt8
                                                          : PixelFormat::UInt16;
}

nlohmann::json writeSimulation(const std::filesystem::path& dir, const Scene& scene,
                               const SimResult& result) {
  nlohmann::json manifest;
  createFolderAtomic(dir, "simulations", [&](const std::filesystem::path& temporary) {
    const std::string ext = shotExtension(scene.camera);
    const PixelFormat format = shotPixelFormat(scene.camera);
    nlohmann::json files = nlohmann::json::array();
    for (const SimShot& shot : result.shots) {
      const std::string name = shot.name + "." + ext;
      writeImage(temporary / name, shot.image, format);
      files.push_back({{"file", name},
                       {"shot", shot.name},
                       {"sha256", sha256File(temporary / name)},
                       {"clipped_pixels", shot.clippedPixels}});
    }
    writeMapBundle(temporary / "truth.exr", result.truth);
    files.push_back({{"file", "truth.exr"},
                     {"shot", "ground truth"},
                     {"sha256", sha256File(temporary / "truth.exr")}});
    manifest = {{"format", "skinstudio-simulation"},
                {"version", 1},
                {"software_version", SKIN_VERSION},
                {"files", files},
                {"scene", scene.toJson()},
                {"rig_sha256", scene.rig.hash()},
                {"seeds", {{"subject", scene.subject.seed}, {"noise", scene.noiseSeed}}},
                {"counters", result.counters.toJson()},
                {"chart", result.chart},
                {"chart_shot", result.chartShot},
                // What `skinstudio fit` needs to read the shots back.
                {"fit", fitHint(scene)}};
    writeFileAtomic(temporary / "manifest.json", jsonText(manifest, 2) + "\n");
  });
  return manifest;
}

void ChartSeriesSpec::check() const {
  if (width < 16 || width > 16384 || height < 16 || height > 16384)
    fail("chart series size ", width, "x", height, " is outside 16..16384 on a side");
  if (leds.empty()) fail("a chart series needs at least one LED");
  if (intensities.empty()) fail("a chart series needs at least one drive level");
  for (double t : intensities)
    if (!(t > 0 && t <= 1)) fail("chart series drive level ", t, " is not in (0, 1]");
  for (const auto& led : leds)
    if (!scene.rig.leds.count(led)) fail("chart series: the rig has no LED named '", led, "'");
  for (const auto& [led, a] : alpha)
    if (!scene.rig.leds.count(led) || !(a > 0))
      fail("chart series: true intensity ", led, "=", a, " names no LED or is not positive");
  scene.check();
}

nlohmann::json writeChartSeries(const std::filesystem::path& dir, const ChartSeriesSpec& spec,
                                const SkinModel& model, const JobContext& ctx) {
  spec.check();
  Scene base = spec.scene;
  if (base.camera.exposureLight.empty()) base.camera.exposureLight = "W57=1";
  base.chartShot = false;
  base.renderMethod = "exact";
  std::set<Effect> effects = {Effect::ColorChecker};
  for (Effect e : {Effect::Defocus, Effect::Vignetting, Effect::Noise, Effect::Clipping,
                   Effect::Response, Effect::Quantisation})
    if (spec.scene.has(e)) effects.insert(e);
  base.effects = effects;
  nlohmann::json manifest;
  // One tabulated model for the whole series, built only if a shot had skin to render (none
  // has: the series builds none).
  sim_detail::LazyTabulatedModel table(model);
  SimCounters counters;
  JobContext shotWork;  // progress is the series' own, one step a shot
  shotWork.cancel = ctx.cancel;
  shotWork.threads = ctx.threads;
  createFolderAtomic(dir, "chart series", [&](const std::filesystem::path& temporary) {
    nlohmann::json shots = nlohmann::json::array();
    nlohmann::json alpha = nlohmann::json::object();
    nlohmann::json placement;
    const std::size_t total = spec.leds.size() * spec.intensities.size();
    std::size_t done = 0;
    for (const auto& led : spec.leds) {
      const auto a = spec.alpha.find(led);
      const double trueAlpha = a == spec.alpha.end() ? 1.0 : a->second;
      alpha[led] = trueAlpha;
      for (double t : spec.intensities) {
        if (ctx.cancelled()) throw Cancelled();
        Scene shot = base;
        shot.lighting = concat(led, "=", trueAlpha * t);
        shot.noiseSeed = base.noiseSeed + 101 * done;
        const SimResult r = sim_detail::simulateWith(
            shot, model, MapBundle::create(spec.width, spec.height), table, shotWork);
        counters.add(r.counters);
        const std::string name = concat(led, "-", static_cast<int>(std::lround(t * 1000)), ".",
                                        shotExtension(base.camera));
        writeImage(temporary / name, r.shots.front().image, shotPixelFormat(base.camera));
        shots.push_back({{"file", name},
                         {"led", led},
                         {"intensity", t},
                         {"sha256", sha256File(temporary / name)},
                         {"clipped_pixels", r.shots.front().clippedPixels}});
        placement = r.chart;
        ctx.report(static_cast<double>(++done) / static_cast<double>(total));
      }
    }
    const Vec3 gamma = base.has(Effect::Response) ? base.camera.gamma : Vec3(1, 1, 1);
    manifest = {{"format", "skinstudio-chart-series"},
                {"version", 1},
                {"software_version", SKIN_VERSION},
                {"shots", shots},
                {"scene", base.toJson()},
                {"rig_sha256", base.rig.hash()},
                {"chart", placement},
                {"counters", counters.toJson()},
                {"truth", {{"gamma", {gamma[0], gamma[1], gamma[2]}}, {"alpha", alpha}}}};
    writeFileAtomic(temporary / "manifest.json", jsonText(manifest, 2) + "\n");
  });
  return manifest;
}

}  // namespace skin
