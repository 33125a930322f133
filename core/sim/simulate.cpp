// The capture simulator's pipeline: the scene's lights → camera weights → radiance per pixel
// (a LUT of camera values built spectrally, or the model per pixel) → the listed effects.
#include "core/sim/simulate.h"

#include <atomic>
#include <cmath>
#include <optional>

#include "core/color/camera.h"
#include "core/lut/lut.h"
#include "core/sim/effects.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin {

namespace {

using sim_detail::EffectInput;
using sim_detail::SubjectMaps;
using sim_detail::Weights;

// Per-light camera weights: value_c = Σ_λ css_c(λ) · light(λ) · r(λ), normalised so that the
// perfect white's green under the exposure light (the first light by default) is the camera's
// white level.
std::vector<Weights> lightWeights(const Scene& scene, const WavelengthGrid& g,
                                  const std::vector<std::pair<std::string, Spectrum>>& lights) {
  const CameraModel camera =
      CameraModel::load(scene.camera.css.empty() ? scene.rig.camera : scene.camera.css, g);
  const std::string& ref = scene.camera.exposureLight;
  const Spectrum exposure = ref.empty() ? lights[0].second
                            : ref.find('=') != std::string::npos
                                ? scene.rig.mixSpectrum(parseLedWeights(ref), g)
                                : loadIlluminant(ref, g);
  double green = 0;
  for (std::size_t i = 0; i < g.size(); ++i) green += camera.css[1][i] * exposure.values[i];
  if (!(green > 0)) fail("the scene's light gives the camera no green signal");
  std::vector<Weights> out;
  for (const auto& [name, light] : lights) {
    Weights w(3, static_cast<Eigen::Index>(g.size()));
    for (std::size_t i = 0; i < g.size(); ++i)
      for (int c = 0; c < 3; ++c)
        w(c, static_cast<Eigen::Index>(i)) = camera.css[static_cast<std::size_t>(c)][i] *
                                             light.values[i] * scene.camera.whiteLevel / green;
    out.push_back(std::move(w));
  }
  return out;
}

// Regions the model cannot represent (patch subjects): a phenomenological vein that absorbs long
// wavelengths more than short ones, and carbon ink that is nearly flat.
void applyForeign(const SubjectMaps& m, std::size_t p, const WavelengthGrid& g,
                  std::vector<double>& r) {
  const double v = m.veinAt(p), t = m.tattooAt(p);
  if (v <= 0 && t <= 0) return;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double x = (g.at(i) - g.start) / (g.end - g.start);
    r[i] *= (1 - 0.5 * v * x) * (1 - 0.85 * t);
  }
}

Image blankImage(int w, int h) {
  Image img;
  img.width = w;
  img.height = h;
  img.channels = 3;
  img.channelNames = {"R", "G", "B"};
  img.pixels.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3, 0.0f);
  return img;
}

// The LUT of camera values under every light ("render.method": "lut"), built spectrally.
Lut cameraLut(const Scene& scene, const SkinModel& model, const std::vector<Weights>& weights,
              const std::vector<std::pair<std::string, Spectrum>>& lights, const JobContext& ctx) {
  LutCondition cond;
  cond.name = "sim-camera";
  for (const auto& [name, light] : lights)
    for (const char* c : {"R", "G", "B"}) cond.features.push_back(name + ":" + c);
  cond.evaluate = [&](std::span<const double> r, std::span<float> f) {
    const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(r.size()));
    for (std::size_t l = 0; l < weights.size(); ++l) {
      const Eigen::Vector3d v = weights[l] * rv;
      for (int c = 0; c < 3; ++c) f[l * 3 + static_cast<std::size_t>(c)] = static_cast<float>(v[c]);
    }
  };
  LutBuildOptions lo;
  lo.bins = scene.renderLutBins;
  return buildLut(model, cond, lo, ctx);
}

// The shots' radiance: spectral per pixel, or interpolated from the camera LUT (pixels the model
// cannot represent are always spectral).
void renderRadiance(const Scene& scene, const SkinModel& model, const SubjectMaps& maps,
                    const std::vector<Weights>& weights,
                    const std::vector<std::pair<std::string, Spectrum>>& lights, SimResult& out,
                    const JobContext& ctx) {
  const WavelengthGrid& g = model.grid();
  const std::size_t nl = weights.size(), n = maps.mask.size();
  std::optional<Lut> renderLut;
  const bool lut = scene.renderMethod == "lut";
  if (lut) {
    renderLut = cameraLut(scene, model, weights, lights, ctx.sub(0, 0.5, "render LUT"));
    out.counters.spectralEvaluations += renderLut->entries();
  }
  const TabulatedSkinModel fast(model);
  std::atomic<std::size_t> spectral{0};
  parallelFor(
      n,
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(g.size());
        std::size_t local = 0;
        for (std::size_t p = b; p < e; ++p) {
          if (maps.mask[p] < 0.5f) continue;
          const SkinParameters sp = model.checkParameters(maps.at(p), RangePolicy::Clamp);
          if (renderLut && !maps.foreign(p)) {
            const std::vector<double> v = renderLut->interpolate(sp);
            for (std::size_t l = 0; l < nl; ++l)
              for (int c = 0; c < 3; ++c)
                out.shots[l].image.at(p, c) =
                    static_cast<float>(v[l * 3 + static_cast<std::size_t>(c)]);
            continue;
          }
          fast.reflectance(sp, r);
          applyForeign(maps, p, g, r);
          ++local;
          const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(r.size()));
          for (std::size_t l = 0; l < nl; ++l) {
            const Eigen::Vector3d v = weights[l] * rv;
            for (int c = 0; c < 3; ++c) out.shots[l].image.at(p, c) = static_cast<float>(v[c]);
          }
        }
        spectral += local;
      },
      ctx.sub(lut ? 0.5 : 0, 1, "rendering"));
  out.counters.spectralEvaluations += spectral;
}

// The pixel pitch: the subject's (maps: bundles without one are taken at 0.3 mm).
double subjectPitch(const MapBundle& subject) {
  const nlohmann::json pitchJson = subject.metadata.value("pixel_mm", nlohmann::json(0.3));
  if (!pitchJson.is_number() || !(pitchJson.get<double>() > 0) ||
      !std::isfinite(pitchJson.get<double>()))
    fail("the subject's pixel_mm metadata must be a positive number, got ", pitchJson.dump());
  return pitchJson.get<double>();
}

// The chart alone, filling the frame, under the first light: the optics and sensor effects of
// the scene apply; the subject's (sss, specular, shading, ao) have nothing to act on.
Scene chartShotScene(const Scene& scene, const WavelengthGrid& grid) {
  Scene chart = scene;
  chart.chartShot = false;
  if (scene.lighting == "capture-pair") {
    std::string weights;
    for (const auto& [led, w] : scene.rig.broadbandWeights(grid))
      weights += (weights.empty() ? "" : ",") + led + "=" + concat(w);
    chart.lighting = weights;
  }
  chart.effects = {Effect::ColorChecker};
  for (Effect e : {Effect::Defocus, Effect::Vignetting, Effect::Noise, Effect::Clipping,
                   Effect::Response, Effect::Quantisation})
    if (scene.has(e)) chart.effects.insert(e);
  chart.noiseSeed = scene.noiseSeed + 7;
  chart.renderMethod = "exact";  // no skin in the frame: nothing to build a LUT for
  return chart;
}

}  // namespace

std::vector<std::pair<std::string, Spectrum>> sceneLights(const Scene& scene,
                                                          const WavelengthGrid& grid) {
  if (scene.lighting == "capture-pair") {
    const Spectrum bb = scene.rig.broadbandSpectrum(grid);
    const Spectrum blue = scene.rig.blueSpectrum(grid);
    Spectrum mix = bb;
    for (std::size_t i = 0; i < grid.size(); ++i)
      mix.values[i] = scene.rig.blueMixDelta * bb.values[i] + blue.values[i];
    mix.name = "broadband+blue";
    return {{"broadband", bb}, {"blue-mix", mix}};
  }
  if (scene.lighting.find('=') != std::string::npos)
    return {{"shot", scene.rig.mixSpectrum(parseLedWeights(scene.lighting), grid)}};
  return {{"shot", loadIlluminant(scene.lighting, grid)}};
}

SimResult simulate(const Scene& scene, const SkinModel& model, const JobContext& ctx) {
  SimResult out = simulate(scene, model, makeSubject(scene.subject), ctx);
  if (!scene.chartShot) return out;
  SimResult c = simulate(chartShotScene(scene, model.grid()), model,
                         MapBundle::create(out.truth.width, out.truth.height), ctx);
  c.shots.front().name = "chart";
  out.shots.push_back(std::move(c.shots.front()));
  out.chartShot = c.chart;
  for (const auto& [name, count] : c.counters.effectsRun) out.counters.effectsRun[name] += count;
  out.counters.spectralEvaluations += c.counters.spectralEvaluations;
  out.counters.effectBufferBytes += c.counters.effectBufferBytes;
  return out;
}

SimResult simulate(const Scene& scene, const SkinModel& model, const MapBundle& subject,
                   const JobContext& ctx) {
  const WavelengthGrid& g = model.grid();
  const auto lights = sceneLights(scene, g);
  const std::vector<Weights> weights = lightWeights(scene, g, lights);
  SimResult out;
  out.truth = subject;
  for (const auto& [name, light] : lights)
    out.shots.push_back({name, blankImage(subject.width, subject.height), 0});
  const SubjectMaps maps(subject);
  if ((scene.has(Effect::ColorChecker) || scene.chartShot) &&
      (subject.width < 16 || subject.height < 16))
    fail("a ColorChecker needs at least 16 x 16 pixels; the subject is ", subject.width, "x",
         subject.height);
  renderRadiance(scene, model, maps, weights, lights, out, ctx);
  const EffectInput in{scene, model, subject, maps, weights, subjectPitch(subject)};
  // Only the listed effects, in physical order: an effect not listed is not computed at all.
  for (Effect effect : effectOrder())
    if (scene.has(effect) && sim_detail::effectStep(effect)(in, out))
      out.counters.effectsRun[std::string(effectName(effect))] += static_cast<int>(lights.size());
  return out;
}

}  // namespace skin
