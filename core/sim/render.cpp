#include "core/sim/render.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>
#include <set>

#include "core/color/camera.h"
#include "core/color/colorimetry.h"
#include "core/lut/lut.h"
#include "core/render/render.h"
#include "core/spectral/registry.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {

namespace {

using Weights = Eigen::Matrix<double, 3, Eigen::Dynamic>;

// Per-light camera weights: value_c = Σ_λ css_c(λ) · light(λ) · r(λ), normalised so that the
// perfect white's green under the first light is the camera's white level.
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

// The subject's maps, looked up once rather than per pixel.
struct SubjectMaps {
  const std::vector<float>&cm, &betam, &ch, &che, &mask;
  const std::vector<float>* vein;  // null when absent
  const std::vector<float>* tattoo;
  explicit SubjectMaps(const MapBundle& m)
      : cm(m.channel("Cm")),
        betam(m.channel("betam")),
        ch(m.channel("Ch")),
        che(m.channel("Che")),
        mask(m.channel("mask")),
        vein(optional(m, "vein")),
        tattoo(optional(m, "tattoo")) {}
  SkinParameters at(std::size_t p) const { return {cm[p], betam[p], ch[p], che[p]}; }
  double veinAt(std::size_t p) const { return vein ? (*vein)[p] : 0.0; }
  double tattooAt(std::size_t p) const { return tattoo ? (*tattoo)[p] : 0.0; }
  bool foreign(std::size_t p) const { return veinAt(p) > 0 || tattooAt(p) > 0; }

 private:
  static const std::vector<float>* optional(const MapBundle& m, const char* name) {
    const auto it = m.channels.find(name);
    return it == m.channels.end() ? nullptr : &it->second;
  }
};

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

cv::Mat channelMat(Image& img, int c, std::vector<float>& storage) {
  storage.resize(img.pixelCount());
  for (std::size_t p = 0; p < img.pixelCount(); ++p) storage[p] = img.at(p, c);
  return cv::Mat(img.height, img.width, CV_32F, storage.data());
}

// A normalised 2D kernel from the radial profile R(r) at the pixel pitch (energy conserving: the
// per-pixel value already is the total diffuse reflectance, the blur only moves it).
// Radii for a radial profile table: 0, then geometric from pitch/64 to the kernel's reach (the
// profile is sharply peaked near 0, where a pixel-centre sample would overweight the centre).
std::vector<double> profileRadii(double pitchMm, int radius) {
  std::vector<double> r = {0.0};
  const double lo = pitchMm / 64, hi = pitchMm * (radius + 1.5);
  for (int k = 0; k < 160; ++k) r.push_back(lo * std::pow(hi / lo, k / 159.0));
  return r;
}

// A normalised 2D kernel: each pixel weighs the radial profile R(r) averaged over its area (8 × 8
// samples, linear in the table), so the peak near r = 0 is integrated, not sampled. Energy is
// kept: the per-pixel value already is the total diffuse reflectance, the blur only moves it.
cv::Mat radialKernel(const std::vector<double>& profile, const std::vector<double>& radii,
                     double pitchMm, int radius) {
  auto at = [&](double r) {
    const auto it = std::upper_bound(radii.begin(), radii.end(), r);
    if (it == radii.end()) return 0.0;
    const std::size_t j = static_cast<std::size_t>(it - radii.begin());
    const double t = (r - radii[j - 1]) / (radii[j] - radii[j - 1]);
    return std::max(0.0, (1 - t) * profile[j - 1] + t * profile[j]);
  };
  const int size = 2 * radius + 1;
  cv::Mat k(size, size, CV_32F);
  double sum = 0;
  for (int y = -radius; y <= radius; ++y)
    for (int x = -radius; x <= radius; ++x) {
      double v = 0;
      for (int sy = 0; sy < 8; ++sy)
        for (int sx = 0; sx < 8; ++sx)
          v += at(std::hypot(x - 0.4375 + sx / 8.0, y - 0.4375 + sy / 8.0) * pitchMm);
      v = std::hypot(x, y) > radius + 0.5 ? 0.0 : v / 64;
      k.at<float>(y + radius, x + radius) = static_cast<float>(v);
      sum += v;
    }
  if (sum > 0) k /= sum;
  return k;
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
  // The chart alone, filling the frame, under the first light: the optics and sensor effects of
  // the scene apply; the subject's (sss, specular, shading, ao) have nothing to act on.
  Scene chart = scene;
  chart.chartShot = false;
  if (scene.lighting == "capture-pair") {
    std::string weights;
    for (const auto& [led, w] : scene.rig.broadbandWeights(model.grid()))
      weights += (weights.empty() ? "" : ",") + led + "=" + concat(w);
    chart.lighting = weights;
  }
  chart.effects = {Effect::ColorChecker};
  for (Effect e : {Effect::Defocus, Effect::Vignetting, Effect::Noise, Effect::Clipping,
                   Effect::Response, Effect::Quantisation})
    if (scene.has(e)) chart.effects.insert(e);
  chart.noiseSeed = scene.noiseSeed + 7;
  chart.renderMethod = "exact";  // no skin in the frame: nothing to build a LUT for
  SimResult c = simulate(chart, model, MapBundle::create(out.truth.width, out.truth.height), ctx);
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
  const std::size_t nl = lights.size(), n = subject.pixelCount();
  SimResult out;
  out.truth = subject;
  for (const auto& [name, light] : lights)
    out.shots.push_back({name, blankImage(subject.width, subject.height), 0});
  const SubjectMaps maps(subject);
  const auto& mask = maps.mask;
  if ((scene.has(Effect::ColorChecker) || scene.chartShot) &&
      (subject.width < 16 || subject.height < 16))
    fail("a ColorChecker needs at least 16 x 16 pixels; the subject is ", subject.width, "x",
         subject.height);
  JobContext work = ctx;

  // 1. Radiance: spectral per pixel, or interpolated from a LUT of camera values built spectrally.
  std::optional<Lut> renderLut;
  if (scene.renderMethod == "lut") {
    LutCondition cond;
    cond.name = "sim-camera";
    for (const auto& [name, light] : lights)
      for (const char* c : {"R", "G", "B"}) cond.features.push_back(name + ":" + c);
    cond.evaluate = [&](std::span<const double> r, std::span<float> f) {
      const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(r.size()));
      for (std::size_t l = 0; l < nl; ++l) {
        const Eigen::Vector3d v = weights[l] * rv;
        for (int c = 0; c < 3; ++c)
          f[l * 3 + static_cast<std::size_t>(c)] = static_cast<float>(v[c]);
      }
    };
    LutBuildOptions lo;
    lo.bins = scene.renderLutBins;
    work.stage = "render LUT";
    renderLut = buildLut(model, cond, lo, work);
    out.counters.spectralEvaluations += renderLut->entries();
  }
  const TabulatedSkinModel fast(model);
  std::atomic<std::size_t> spectral{0};
  work.stage = "rendering";
  parallelFor(
      n,
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(g.size());
        std::size_t local = 0;
        for (std::size_t p = b; p < e; ++p) {
          if (mask[p] < 0.5f) continue;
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
      work);
  out.counters.spectralEvaluations += spectral;

  auto ran = [&](Effect e) {
    out.counters.effectsRun[std::string(effectName(e))] += static_cast<int>(nl);
  };
  // The pixel pitch: the subject's (maps: bundles without one are taken at 0.3 mm).
  const nlohmann::json pitchJson = subject.metadata.value("pixel_mm", nlohmann::json(0.3));
  if (!pitchJson.is_number() || !(pitchJson.get<double>() > 0) ||
      !std::isfinite(pitchJson.get<double>()))
    fail("the subject's pixel_mm metadata must be a positive number, got ", pitchJson.dump());
  const double pitch = pitchJson.get<double>();
  auto requireChannel = [&](const char* name, Effect e) -> const std::vector<float>& {
    const auto it = subject.channels.find(name);
    if (it == subject.channels.end())
      fail("effect '", effectName(e), "' needs the subject's '", name, "' map");
    return it->second;
  };

  for (Effect effect : effectOrder()) {
    if (!scene.has(effect)) continue;  // not listed: not computed, nothing allocated
    bool applied = true;               // false when there was nothing to act on
    switch (effect) {
      case Effect::Subsurface: {
        // Two kernels per channel, for the subject's low and high blood (the strongest lever on
        // the diffusion length), blended per pixel by its Ch: spatially varying, two filters.
        std::vector<double> chs;
        for (std::size_t p = 0; p < n; ++p)
          if (mask[p] >= 0.5f) chs.push_back(maps.ch[p]);
        if (chs.empty()) {
          applied = false;
          break;
        }
        std::sort(chs.begin(), chs.end());
        std::vector<double> cms;
        for (std::size_t p = 0; p < n; ++p)
          if (mask[p] >= 0.5f) cms.push_back(maps.cm[p]);
        std::nth_element(cms.begin(), cms.begin() + static_cast<std::ptrdiff_t>(cms.size() / 2),
                         cms.end());
        const double chLow = chs[chs.size() / 10], chHigh = chs[chs.size() * 9 / 10];
        const double cm = cms[cms.size() / 2];
        const int radius = std::clamp(static_cast<int>(std::ceil(4.0 / pitch)), 1, 400);  // 4 mm
        const std::vector<double> rMm = profileRadii(pitch, radius);
        std::vector<float> storage, skinStorage(mask.size());
        for (std::size_t p = 0; p < n; ++p) skinStorage[p] = mask[p] < 0.5f ? 0.0f : 1.0f;
        const cv::Mat skin(subject.height, subject.width, CV_32F, skinStorage.data());
        auto blurShot = [&](Image& img, const Eigen::MatrixXd& w) {
          const auto lowProfiles = model.weightedProfile({cm, 0.5, chLow, 0.25}, w, rMm, {});
          const auto highProfiles = model.weightedProfile({cm, 0.5, chHigh, 0.25}, w, rMm, {});
          for (int c = 0; c < 3; ++c) {
            cv::Mat src = channelMat(img, c, storage).clone();
            const cv::Mat kLow =
                radialKernel(lowProfiles[static_cast<std::size_t>(c)], rMm, pitch, radius);
            const cv::Mat kHigh =
                radialKernel(highProfiles[static_cast<std::size_t>(c)], rMm, pitch, radius);
            // Normalised convolution: light stays within the skin (the mask), so the face's
            // edge neither darkens nor glows into the background.
            cv::Mat low, high, lowWeight, highWeight;
            cv::filter2D(src, low, CV_32F, kLow, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
            cv::filter2D(src, high, CV_32F, kHigh, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
            cv::filter2D(skin, lowWeight, CV_32F, kLow, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
            cv::filter2D(skin, highWeight, CV_32F, kHigh, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
            low /= cv::max(lowWeight, 1e-6);
            high /= cv::max(highWeight, 1e-6);
            out.counters.effectBufferBytes += 5 * n * sizeof(float);
            for (int y = 0; y < img.height; ++y)
              for (int x = 0; x < img.width; ++x) {
                const std::size_t p =
                    static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) +
                    static_cast<std::size_t>(x);
                const double t = chHigh > chLow
                                     ? std::clamp((maps.ch[p] - chLow) / (chHigh - chLow), 0.0, 1.0)
                                     : 0.0;
                img.at(p, c) = mask[p] < 0.5f ? 0.0f
                                              : static_cast<float>((1 - t) * low.at<float>(y, x) +
                                                                   t * high.at<float>(y, x));
              }
          }
        };
        if (scene.lighting == "capture-pair") {
          // The mixed shot is δ × broadband + the blue LED alone; blur each light with its own
          // profiles (light is additive), so the blue LED's shorter diffusion is represented.
          const double delta = scene.rig.blueMixDelta;
          Image blueOnly = out.shots[1].image;
          for (std::size_t i = 0; i < blueOnly.pixels.size(); ++i)
            blueOnly.pixels[i] -= static_cast<float>(delta) * out.shots[0].image.pixels[i];
          out.counters.effectBufferBytes += blueOnly.pixels.size() * sizeof(float);
          blurShot(out.shots[0].image, weights[0]);
          blurShot(blueOnly, weights[1] - delta * weights[0]);
          for (std::size_t i = 0; i < blueOnly.pixels.size(); ++i)
            out.shots[1].image.pixels[i] =
                static_cast<float>(delta) * out.shots[0].image.pixels[i] + blueOnly.pixels[i];
        } else {
          for (std::size_t l = 0; l < nl; ++l) blurShot(out.shots[l].image, weights[l]);
        }
        break;
      }
      case Effect::Specular: {
        // Schlick's Fresnel for skin (n ≈ 1.4, F0 ≈ 0.028), viewed along the z axis, a fraction
        // leaking through the crossed polarisers, in the light's own colour.
        const auto& nz = requireChannel("normal_z", effect);
        for (std::size_t l = 0; l < nl; ++l) {
          const Eigen::Vector3d white = weights[l].rowwise().sum();
          for (std::size_t p = 0; p < n; ++p) {
            if (mask[p] < 0.5f) continue;
            const double f = 0.028 + 0.972 * std::pow(1 - std::clamp<double>(nz[p], 0, 1), 5);
            for (int c = 0; c < 3; ++c)
              out.shots[l].image.at(p, c) +=
                  static_cast<float>(scene.camera.specularLeak * f * white[c]);
          }
        }
        break;
      }
      case Effect::Shading: {
        // The sphere's LEDs fill the hemisphere in front of the subject: irradiance (1 + n_z)/2.
        const auto& nz = requireChannel("normal_z", effect);
        for (auto& shot : out.shots)
          for (std::size_t p = 0; p < n; ++p)
            for (int c = 0; c < 3; ++c) shot.image.at(p, c) *= static_cast<float>((1 + nz[p]) / 2);
        break;
      }
      case Effect::AmbientOcclusion: {
        // Occlusion by the neighbourhood rising above a point (5 mm radius, 2 mm for full shadow).
        const auto& h = requireChannel("height", effect);
        const std::vector<float> factor =
            heightFieldOcclusion(h, subject.width, subject.height, pitch, scene.camera.aoStrength);
        out.counters.effectBufferBytes += n * sizeof(float);
        for (auto& shot : out.shots)
          for (std::size_t p = 0; p < n; ++p)
            for (int c = 0; c < 3; ++c) shot.image.at(p, c) *= factor[p];
        break;
      }
      case Effect::ColorChecker: {
        // 4 × 6 patches in the lower right corner (filling the frame when there is no skin in
        // it: the chart shot), each rendered spectrally under each light.
        const auto patches = resampleAll(loadBuiltin("colorchecker-ohta"), g);
        const bool chartOnly =
            std::none_of(mask.begin(), mask.end(), [](float v) { return v >= 0.5f; });
        const int cell = chartOnly
                             ? std::max(2, std::min(subject.width * 2 / 13, subject.height * 2 / 9))
                             : std::max(2, std::min(subject.width, subject.height) / 24);
        const int x0 =
            chartOnly ? (subject.width - 6 * cell) / 2 : subject.width - 6 * cell - cell / 2;
        const int y0 =
            chartOnly ? (subject.height - 4 * cell) / 2 : subject.height - 4 * cell - cell / 2;
        if (x0 < 0 || y0 < 0) fail("the image is too small for a ColorChecker");
        for (std::size_t l = 0; l < nl; ++l)
          for (int i = 0; i < 24; ++i) {
            const Eigen::Map<const Eigen::VectorXd> rv(
                patches[static_cast<std::size_t>(i)].values.data(),
                static_cast<Eigen::Index>(g.size()));
            const Eigen::Vector3d v = weights[l] * rv;
            const int px = x0 + (i % 6) * cell, py = y0 + (i / 6) * cell;
            for (int y = py; y < py + cell; ++y)
              for (int x = px; x < px + cell; ++x) {
                const std::size_t p =
                    static_cast<std::size_t>(y) * static_cast<std::size_t>(subject.width) +
                    static_cast<std::size_t>(x);
                const bool border =
                    x - px < std::max(1, cell / 8) || y - py < std::max(1, cell / 8);
                for (int c = 0; c < 3; ++c)
                  out.shots[l].image.at(p, c) = border ? 0.0f : static_cast<float>(v[c]);
                out.truth.channel("mask")[p] = 0;
              }
          }
        out.chart = {{"x", x0},   {"y", y0},      {"cell", cell},
                     {"rows", 4}, {"columns", 6}, {"reflectances", "colorchecker-ohta"}};
        break;
      }
      case Effect::Defocus: {
        if (scene.camera.defocusSigmaPx <= 0) {
          applied = false;
          break;
        }
        for (auto& shot : out.shots) {
          cv::Mat m(shot.image.height, shot.image.width, CV_32FC3, shot.image.pixels.data());
          cv::GaussianBlur(m, m, cv::Size(0, 0), scene.camera.defocusSigmaPx, 0,
                           cv::BORDER_REFLECT);
        }
        break;
      }
      case Effect::Vignetting: {
        const double cx = 0.5 * subject.width, cy = 0.5 * subject.height,
                     corner = std::hypot(cx, cy);
        for (auto& shot : out.shots)
          for (int y = 0; y < subject.height; ++y)
            for (int x = 0; x < subject.width; ++x) {
              const double r = std::hypot(x + 0.5 - cx, y + 0.5 - cy) / corner;
              const double f = 1 / std::pow(1 + scene.camera.vignetting * r * r, 2);
              for (int c = 0; c < 3; ++c)
                shot.image.at(
                    static_cast<std::size_t>(y) * static_cast<std::size_t>(subject.width) +
                        static_cast<std::size_t>(x),
                    c) *= static_cast<float>(f);
            }
        break;
      }
      case Effect::Noise: {
        // Poisson photon noise on the electrons, Gaussian read noise; one seeded stream per
        // shot and row, so the result does not depend on the thread count.
        const double well = scene.camera.fullWellElectrons, read = scene.camera.readNoiseElectrons;
        for (std::size_t l = 0; l < nl; ++l) {
          Image& img = out.shots[l].image;
          parallelFor(static_cast<std::size_t>(img.height), [&](std::size_t y0, std::size_t y1) {
            for (std::size_t y = y0; y < y1; ++y) {
              std::mt19937_64 rng(scene.noiseSeed * 0x9E3779B97F4A7C15ull + l * 1000003 + y);
              std::normal_distribution<double> gauss(0.0, 1.0);
              for (std::size_t x = 0; x < static_cast<std::size_t>(img.width); ++x)
                for (int c = 0; c < 3; ++c) {
                  float& v = img.at(y * static_cast<std::size_t>(img.width) + x, c);
                  const double electrons = std::max(0.0, static_cast<double>(v)) * well;
                  double e =
                      electrons <= 0 ? 0.0  // Poisson(0) is 0; the distribution needs a mean > 0
                      : electrons < 30
                          ? static_cast<double>(std::poisson_distribution<long>(electrons)(rng))
                          : electrons + std::sqrt(electrons) * gauss(rng);
                  e += read * gauss(rng);
                  v = static_cast<float>(e / well);
                }
            }
          });
        }
        break;
      }
      case Effect::Clipping: {
        for (auto& shot : out.shots)
          for (std::size_t p = 0; p < n; ++p) {
            bool clipped = false;
            for (int c = 0; c < 3; ++c) {
              float& v = shot.image.at(p, c);
              if (v >= 1.0f) {
                v = 1.0f;
                clipped = true;
              }
              v = std::max(v, 0.0f);
            }
            shot.clippedPixels += clipped;
          }
        break;
      }
      case Effect::Response: {
        // DG = (wb · linear)^γ, the paper's camera model (Appendix A, Eq. 5) and the rig
        // profile's convention, so the same γ encodes here and decodes in the fit.
        for (auto& shot : out.shots)
          for (std::size_t p = 0; p < n; ++p)
            for (int c = 0; c < 3; ++c) {
              float& v = shot.image.at(p, c);
              v = static_cast<float>(
                  std::pow(std::max(0.0, scene.camera.whiteBalance[c] * v), scene.camera.gamma[c]));
            }
        break;
      }
      case Effect::Quantisation: {
        const double levels = std::pow(2.0, scene.camera.bitDepth) - 1;
        for (auto& shot : out.shots)
          for (float& v : shot.image.pixels)
            v = static_cast<float>(
                std::round(std::clamp(static_cast<double>(v), 0.0, 1.0) * levels) / levels);
        break;
      }
    }
    if (applied) ran(effect);
  }
  return out;
}

}  // namespace skin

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
    nlohmann::json effects = nlohmann::json::object();
    for (const auto& [k, v] : result.counters.effectsRun) effects[k] = v;
    manifest = {{"format", "skinstudio-simulation"},
                {"version", 1},
                {"software_version", SKIN_VERSION},
                {"files", files},
                {"scene", scene.toJson()},
                {"rig_sha256", scene.rig.hash()},
                {"seeds", {{"subject", scene.subject.seed}, {"noise", scene.noiseSeed}}},
                {"counters",
                 {{"spectral_evaluations", result.counters.spectralEvaluations},
                  {"effects_run", effects},
                  {"effect_buffer_bytes", result.counters.effectBufferBytes}}},
                {"chart", result.chart},
                {"chart_shot", result.chartShot},
                // What `skinstudio fit` needs to read the shots back.
                {"fit", fitHint(scene)}};
    writeFileAtomic(temporary / "manifest.json", jsonText(manifest, 2) + "\n");
  });
  return manifest;
}

nlohmann::json writeChartSeries(const std::filesystem::path& dir, const ChartSeriesSpec& spec,
                                const SkinModel& model, const JobContext& ctx) {
  if (spec.leds.empty()) fail("a chart series needs at least one LED");
  if (spec.intensities.empty()) fail("a chart series needs at least one drive level");
  for (double t : spec.intensities)
    if (!(t > 0 && t <= 1)) fail("chart series drive level ", t, " is not in (0, 1]");
  for (const auto& led : spec.leds)
    if (!spec.scene.rig.leds.count(led)) fail("chart series: the rig has no LED named '", led, "'");
  for (const auto& [led, a] : spec.alpha)
    if (!spec.scene.rig.leds.count(led) || !(a > 0))
      fail("chart series: true intensity ", led, "=", a, " names no LED or is not positive");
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
        const SimResult r = simulate(shot, model, MapBundle::create(spec.width, spec.height));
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
                {"truth", {{"gamma", {gamma[0], gamma[1], gamma[2]}}, {"alpha", alpha}}}};
    writeFileAtomic(temporary / "manifest.json", jsonText(manifest, 2) + "\n");
  });
  return manifest;
}

}  // namespace skin
