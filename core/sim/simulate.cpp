// The capture simulator's pipeline: the scene's lights → camera weights → radiance per pixel
// (a LUT of camera values built spectrally, or the model per pixel) → the listed effects.
#include "core/sim/simulate.h"

#include <algorithm>
#include <atomic>
#include <chrono>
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
using sim_detail::LazyTabulatedModel;
using sim_detail::SubjectMaps;
using sim_detail::Weights;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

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

// The shots' camera values on the nodes of a LUT over (∛Cm, βm, ∛Ch, Che) ("render.method":
// "lut"), built spectrally as buildLut does but with the simulation's own tabulated model
// (buildLut would build one of its own beside it).
struct CameraTable {
  LutAxes axes;
  std::vector<float> rows;  // entries × (3 × lights)
  std::size_t stride = 0;
};

CameraTable cameraTable(const Scene& scene, const SkinModel& model,
                        const std::vector<Weights>& weights, LazyTabulatedModel& table,
                        SimCounters& counters, const JobContext& ctx) {
  CameraTable t;
  t.axes = LutAxes::uniform(model.config(), scene.renderLutBins);
  t.stride = 3 * weights.size();
  t.rows.assign(t.axes.entries() * t.stride, 0.0f);
  const TabulatedSkinModel& fast = table.get(counters.tabulatedModels);
  const auto s = t.axes.sizes();
  const std::size_t nl = model.grid().size();
  // The dermis depends on Ch alone: one dipole spectrum per Ch bin.
  std::vector<std::vector<double>> dermis(s[2]);
  for (std::size_t k = 0; k < s[2]; ++k) {
    const double v = t.axes.cubeRootCh[k];
    dermis[k] = fast.dermisTotals(v * v * v);
  }
  std::atomic<std::size_t> evaluated{0};
  // One task per (Cm, Ch) pair: every βm and Che of it share the dermis spectrum.
  parallelFor(
      s[0] * s[2],
      [&](std::size_t begin, std::size_t end) {
        std::vector<double> r(nl);
        std::size_t local = 0;
        for (std::size_t task = begin; task < end; ++task) {
          const std::size_t i = task / s[2], k = task % s[2];
          for (std::size_t j = 0; j < s[1]; ++j)
            for (std::size_t l = 0; l < s[3]; ++l) {
              const std::size_t e = t.axes.index(i, j, k, l);
              fast.reflectanceWithDermis(t.axes.parametersAt(e), dermis[k], r);
              ++local;
              const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(nl));
              for (std::size_t li = 0; li < weights.size(); ++li) {
                const Eigen::Vector3d c = weights[li] * rv;
                for (int ch = 0; ch < 3; ++ch)
                  t.rows[e * t.stride + li * 3 + static_cast<std::size_t>(ch)] =
                      static_cast<float>(c[ch]);
              }
            }
        }
        evaluated += local;
      },
      ctx);
  counters.spectralEvaluations += evaluated;
  return t;
}

// The shots' radiance: spectral per pixel, or interpolated from the camera table (pixels the
// model cannot represent are always spectral). The tabulated model is asked for only when a
// pixel or the table needs it: a frame without skin builds none.
void renderRadiance(const Scene& scene, const SkinModel& model, const SubjectMaps& maps,
                    const std::vector<Weights>& weights, LazyTabulatedModel& table, SimResult& out,
                    const JobContext& ctx) {
  const WavelengthGrid& g = model.grid();
  const std::size_t nl = weights.size(), n = maps.mask.size();
  const bool skin =
      std::any_of(maps.mask.begin(), maps.mask.end(), [](float m) { return m >= 0.5f; });
  if (!skin) return;  // every pixel stays black
  std::optional<CameraTable> lut;
  const bool useLut = scene.renderMethod == "lut";
  if (useLut)
    lut = cameraTable(scene, model, weights, table, out.counters, ctx.sub(0, 0.5, "render LUT"));
  std::atomic<std::size_t> spectral{0};
  parallelFor(
      n,
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(g.size()), v(lut ? lut->stride : 0);
        std::size_t local = 0;
        const TabulatedSkinModel* fast = nullptr;  // asked for at this chunk's first spectral pixel
        for (std::size_t p = b; p < e; ++p) {
          if (maps.mask[p] < 0.5f) continue;
          const SkinParameters sp = model.checkParameters(maps.at(p), RangePolicy::Clamp);
          if (lut && !maps.foreign(p)) {
            lut->axes.interpolate(sp, lut->rows, lut->stride, v);
            for (std::size_t l = 0; l < nl; ++l)
              for (int c = 0; c < 3; ++c)
                out.shots[l].image.at(p, c) =
                    static_cast<float>(v[l * 3 + static_cast<std::size_t>(c)]);
            continue;
          }
          if (!fast) fast = &table.get(out.counters.tabulatedModels);
          fast->reflectance(sp, r);
          applyForeign(maps, p, g, r);
          ++local;
          const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(r.size()));
          for (std::size_t l = 0; l < nl; ++l) {
            const Eigen::Vector3d c = weights[l] * rv;
            for (int ch = 0; ch < 3; ++ch) out.shots[l].image.at(p, ch) = static_cast<float>(c[ch]);
          }
        }
        spectral += local;
      },
      ctx.sub(useLut ? 0.5 : 0, 1, "rendering"));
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
  // The chart is the shot's frame (simulateWith's chartFrame), not the colorchecker effect.
  chart.effects.clear();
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

void SimCounters::add(const SimCounters& o) {
  spectralEvaluations += o.spectralEvaluations;
  tabulatedModels += o.tabulatedModels;
  blurs += o.blurs;
  noiseDraws += o.noiseDraws;
  for (const auto& [name, shots] : o.effectsRun) effectsRun[name] += shots;
  for (const auto& [name, pixels] : o.effectPixels) effectPixels[name] += pixels;
  chartShotPixels += o.chartShotPixels;
  effectBufferBytes += o.effectBufferBytes;
}

nlohmann::json SimCounters::toJson() const {
  nlohmann::json run = nlohmann::json::object(), pixels = nlohmann::json::object();
  for (const auto& [k, v] : effectsRun) run[k] = v;
  for (const auto& [k, v] : effectPixels) pixels[k] = v;
  return {{"spectral_evaluations", spectralEvaluations},
          {"tabulated_models_built", tabulatedModels},
          {"blurs", blurs},
          {"noise_draws", noiseDraws},
          {"effects_run", run},
          {"effect_pixels", pixels},
          {"chart_shot_pixels", chartShotPixels},
          {"effect_buffer_bytes", effectBufferBytes}};
}

SimResult simulate(const Scene& scene, const SkinModel& model, const JobContext& ctx) {
  const auto t0 = Clock::now();
  MapBundle subject = makeSubject(scene.subject);
  const double subjectSeconds = secondsSince(t0);
  LazyTabulatedModel table(model);
  SimResult out = sim_detail::simulateWith(scene, model, std::move(subject), table, ctx);
  out.stageSeconds["subject"] = subjectSeconds;
  if (!scene.chartShot) return out;
  const auto t1 = Clock::now();
  SimResult c = sim_detail::simulateWith(chartShotScene(scene, model.grid()), model,
                                         MapBundle::create(out.truth.width, out.truth.height),
                                         table, ctx, true);
  c.shots.front().name = "chart";
  out.shots.push_back(std::move(c.shots.front()));
  out.chartShot = c.chart;
  out.counters.add(c.counters);
  out.stageSeconds["chart_shot"] = secondsSince(t1);
  return out;
}

SimResult simulate(const Scene& scene, const SkinModel& model, const MapBundle& subject,
                   const JobContext& ctx) {
  LazyTabulatedModel table(model);
  return sim_detail::simulateWith(scene, model, subject, table, ctx);
}

SimResult sim_detail::simulateWith(const Scene& scene, const SkinModel& model, MapBundle truth,
                                   LazyTabulatedModel& table, const JobContext& ctx,
                                   bool chartFrame) {
  const WavelengthGrid& g = model.grid();
  const auto lights = sceneLights(scene, g);
  const std::vector<Weights> weights = lightWeights(scene, g, lights);
  SimResult out;
  // The subject becomes the truth without a copy (hundreds of MiB at 2048²); the effects read it
  // as the subject, and only the colorchecker, after every effect that reads the mask, writes it.
  out.truth = std::move(truth);
  const MapBundle& subject = out.truth;
  for (const auto& [name, light] : lights)
    out.shots.push_back({name, blankImage(subject.width, subject.height), 0});
  const SubjectMaps maps(subject);
  if ((scene.has(Effect::ColorChecker) || scene.chartShot || chartFrame) &&
      (subject.width < 16 || subject.height < 16))
    fail("a ColorChecker needs at least 16 x 16 pixels; the subject is ", subject.width, "x",
         subject.height);
  auto t0 = Clock::now();
  renderRadiance(scene, model, maps, weights, table, out, ctx);
  out.stageSeconds["radiance"] = secondsSince(t0);
  const EffectInput in{scene, model, subject, maps, weights, subjectPitch(subject)};
  // Only the listed effects, in physical order: an effect not listed is not computed at all.
  // Each counts itself as it works (effects.cpp).
  for (Effect effect : effectOrder()) {
    t0 = Clock::now();
    if (chartFrame && effect == Effect::ColorChecker)
      sim_detail::paintChart(in, out, [&](std::size_t px) { out.counters.chartShotPixels += px; });
    else if (scene.has(effect))
      sim_detail::effectStep(effect)(in, out);
    else
      continue;
    out.stageSeconds[std::string(effectName(effect))] = secondsSince(t0);
  }
  return out;
}

}  // namespace skin
