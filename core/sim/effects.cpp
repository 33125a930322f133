// The simulator's effects, one function each, in physical order: scene (sss, specular, shading,
// ao, colorchecker), optics (defocus, vignetting), sensor (noise, clipping), encoding (response,
// quantisation). docs/simulator.md describes each.
#include "core/sim/effects.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/render/render.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin::sim_detail {

namespace {

const std::vector<float>& requireChannel(const EffectInput& in, const char* name, Effect e) {
  const auto it = in.subject.channels.find(name);
  if (it == in.subject.channels.end())
    fail("effect '", effectName(e), "' needs the subject's '", name, "' map");
  return it->second;
}

// One shot done by effect e, `pixels` the count its loop wrote: the counters say what ran.
void counted(SimResult& out, Effect e, std::size_t pixels) {
  const std::string name(effectName(e));
  ++out.counters.effectsRun[name];
  out.counters.effectPixels[name] += pixels;
}

// Every image convolution of the effects goes through here, so `blurs` counts them.
void convolve(const cv::Mat& src, cv::Mat& dst, const cv::Mat& kernel, SimCounters& counters) {
  cv::filter2D(src, dst, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  ++counters.blurs;
}

cv::Mat channelMat(Image& img, int c, std::vector<float>& storage) {
  storage.resize(img.pixelCount());
  for (std::size_t p = 0; p < img.pixelCount(); ++p) storage[p] = img.at(p, c);
  return cv::Mat(img.height, img.width, CV_32F, storage.data());
}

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

// The two kernels' setting: the subject's low and high blood (the strongest lever on the
// diffusion length) at its median melanin, the pixels that are skin, the kernels' reach.
struct SssKernels {
  double chLow = 0, chHigh = 0, cm = 0;
  int radius = 1;
  std::vector<double> rMm;
  std::vector<float> skinStorage;
};

// One shot blurred per channel with the low- and high-blood kernels, blended per pixel by Ch.
// Returns the pixels written.
std::size_t blurShot(const EffectInput& in, const SssKernels& k, Image& img,
                     const Eigen::MatrixXd& w, SimResult& out) {
  const std::size_t n = in.subject.pixelCount();
  const auto& mask = in.maps.mask;
  const cv::Mat skin(in.subject.height, in.subject.width, CV_32F,
                     const_cast<float*>(k.skinStorage.data()));
  std::vector<float> storage;
  const auto lowProfiles = in.model.weightedProfile({k.cm, 0.5, k.chLow, 0.25}, w, k.rMm, {});
  const auto highProfiles = in.model.weightedProfile({k.cm, 0.5, k.chHigh, 0.25}, w, k.rMm, {});
  std::size_t written = 0;
  for (int c = 0; c < 3; ++c) {
    cv::Mat src = channelMat(img, c, storage).clone();
    const cv::Mat kLow =
        radialKernel(lowProfiles[static_cast<std::size_t>(c)], k.rMm, in.pitchMm, k.radius);
    const cv::Mat kHigh =
        radialKernel(highProfiles[static_cast<std::size_t>(c)], k.rMm, in.pitchMm, k.radius);
    // Normalised convolution: light stays within the skin (the mask), so the face's edge
    // neither darkens nor glows into the background.
    cv::Mat low, high, lowWeight, highWeight;
    convolve(src, low, kLow, out.counters);
    convolve(src, high, kHigh, out.counters);
    convolve(skin, lowWeight, kLow, out.counters);
    convolve(skin, highWeight, kHigh, out.counters);
    low /= cv::max(lowWeight, 1e-6);
    high /= cv::max(highWeight, 1e-6);
    out.counters.effectBufferBytes += 5 * n * sizeof(float);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) +
                              static_cast<std::size_t>(x);
        const double t =
            k.chHigh > k.chLow
                ? std::clamp((in.maps.ch[p] - k.chLow) / (k.chHigh - k.chLow), 0.0, 1.0)
                : 0.0;
        img.at(p, c) =
            mask[p] < 0.5f
                ? 0.0f
                : static_cast<float>((1 - t) * low.at<float>(y, x) + t * high.at<float>(y, x));
        written += c == 0;
      }
  }
  return written;
}

// Two kernels per channel, for the subject's low and high blood, blended per pixel by its Ch:
// spatially varying, two filters.
void subsurface(const EffectInput& in, SimResult& out) {
  const std::size_t n = in.subject.pixelCount();
  const auto& mask = in.maps.mask;
  std::vector<double> chs;
  for (std::size_t p = 0; p < n; ++p)
    if (mask[p] >= 0.5f) chs.push_back(in.maps.ch[p]);
  if (chs.empty()) return;  // no skin to scatter in
  std::sort(chs.begin(), chs.end());
  std::vector<double> cms;
  for (std::size_t p = 0; p < n; ++p)
    if (mask[p] >= 0.5f) cms.push_back(in.maps.cm[p]);
  std::nth_element(cms.begin(), cms.begin() + static_cast<std::ptrdiff_t>(cms.size() / 2),
                   cms.end());
  SssKernels k;
  k.chLow = chs[chs.size() / 10];
  k.chHigh = chs[chs.size() * 9 / 10];
  k.cm = cms[cms.size() / 2];
  k.radius = std::clamp(static_cast<int>(std::ceil(4.0 / in.pitchMm)), 1, 400);  // 4 mm
  k.rMm = profileRadii(in.pitchMm, k.radius);
  k.skinStorage.resize(mask.size());
  for (std::size_t p = 0; p < n; ++p) k.skinStorage[p] = mask[p] < 0.5f ? 0.0f : 1.0f;
  if (in.scene.lighting == "capture-pair") {
    // The mixed shot is δ × broadband + the blue LED alone; blur each light with its own
    // profiles (light is additive), so the blue LED's shorter diffusion is represented.
    const double delta = in.scene.rig.blueMixDelta;
    Image blueOnly = out.shots[1].image;
    for (std::size_t i = 0; i < blueOnly.pixels.size(); ++i)
      blueOnly.pixels[i] -= static_cast<float>(delta) * out.shots[0].image.pixels[i];
    out.counters.effectBufferBytes += blueOnly.pixels.size() * sizeof(float);
    counted(out, Effect::Subsurface, blurShot(in, k, out.shots[0].image, in.weights[0], out));
    const std::size_t blue = blurShot(in, k, blueOnly, in.weights[1] - delta * in.weights[0], out);
    for (std::size_t i = 0; i < blueOnly.pixels.size(); ++i)
      out.shots[1].image.pixels[i] =
          static_cast<float>(delta) * out.shots[0].image.pixels[i] + blueOnly.pixels[i];
    counted(out, Effect::Subsurface, blue);
  } else {
    for (std::size_t l = 0; l < in.weights.size(); ++l)
      counted(out, Effect::Subsurface, blurShot(in, k, out.shots[l].image, in.weights[l], out));
  }
}

// Schlick's Fresnel for skin (n ≈ 1.4, F0 ≈ 0.028), viewed along the z axis, a fraction leaking
// through the crossed polarisers, in the light's own colour.
void specular(const EffectInput& in, SimResult& out) {
  const auto& nz = requireChannel(in, "normal_z", Effect::Specular);
  if (in.scene.camera.specularLeak <= 0) return;  // strength zero: nothing leaks
  const std::size_t n = in.subject.pixelCount();
  for (std::size_t l = 0; l < in.weights.size(); ++l) {
    const Eigen::Vector3d white = in.weights[l].rowwise().sum();
    std::size_t written = 0;
    for (std::size_t p = 0; p < n; ++p) {
      if (in.maps.mask[p] < 0.5f) continue;
      const double f = 0.028 + 0.972 * std::pow(1 - std::clamp<double>(nz[p], 0, 1), 5);
      for (int c = 0; c < 3; ++c)
        out.shots[l].image.at(p, c) +=
            static_cast<float>(in.scene.camera.specularLeak * f * white[c]);
      ++written;
    }
    counted(out, Effect::Specular, written);
  }
}

// The sphere's LEDs fill the hemisphere in front of the subject: irradiance (1 + n_z)/2.
void shading(const EffectInput& in, SimResult& out) {
  const auto& nz = requireChannel(in, "normal_z", Effect::Shading);
  const std::size_t n = in.subject.pixelCount();
  for (auto& shot : out.shots) {
    std::size_t written = 0;
    for (std::size_t p = 0; p < n; ++p, ++written)
      for (int c = 0; c < 3; ++c) shot.image.at(p, c) *= static_cast<float>((1 + nz[p]) / 2);
    counted(out, Effect::Shading, written);
  }
}

// Occlusion by the neighbourhood rising above a point (5 mm radius, 2 mm for full shadow).
void ambientOcclusion(const EffectInput& in, SimResult& out) {
  const auto& h = requireChannel(in, "height", Effect::AmbientOcclusion);
  if (in.scene.camera.aoStrength <= 0) return;  // strength zero: no darkening
  const std::size_t n = in.subject.pixelCount();
  const std::vector<float> factor = heightFieldOcclusion(h, in.subject.width, in.subject.height,
                                                         in.pitchMm, in.scene.camera.aoStrength);
  out.counters.effectBufferBytes += n * sizeof(float);
  for (auto& shot : out.shots) {
    std::size_t written = 0;
    for (std::size_t p = 0; p < n; ++p, ++written)
      for (int c = 0; c < 3; ++c) shot.image.at(p, c) *= factor[p];
    counted(out, Effect::AmbientOcclusion, written);
  }
}

void defocus(const EffectInput& in, SimResult& out) {
  if (in.scene.camera.defocusSigmaPx <= 0) return;  // strength zero: in focus
  for (auto& shot : out.shots) {
    cv::Mat m(shot.image.height, shot.image.width, CV_32FC3, shot.image.pixels.data());
    cv::GaussianBlur(m, m, cv::Size(0, 0), in.scene.camera.defocusSigmaPx, 0, cv::BORDER_REFLECT);
    ++out.counters.blurs;
    counted(out, Effect::Defocus, shot.image.pixelCount());
  }
}

// Off-axis fall-off (1 + k r²)⁻², r = 1 at the corner.
void vignetting(const EffectInput& in, SimResult& out) {
  if (in.scene.camera.vignetting <= 0) return;  // strength zero: no fall-off
  const int width = in.subject.width, height = in.subject.height;
  const double cx = 0.5 * width, cy = 0.5 * height, corner = std::hypot(cx, cy);
  for (auto& shot : out.shots) {
    std::size_t written = 0;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const double r = std::hypot(x + 0.5 - cx, y + 0.5 - cy) / corner;
        const double f = 1 / std::pow(1 + in.scene.camera.vignetting * r * r, 2);
        for (int c = 0; c < 3; ++c)
          shot.image.at(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                            static_cast<std::size_t>(x),
                        c) *= static_cast<float>(f);
        ++written;
      }
    counted(out, Effect::Vignetting, written);
  }
}

// Poisson photon noise on the electrons, Gaussian read noise; one seeded stream per shot and
// row, so the result does not depend on the thread count.
void noise(const EffectInput& in, SimResult& out) {
  const double well = in.scene.camera.fullWellElectrons, read = in.scene.camera.readNoiseElectrons;
  const std::uint64_t seed = in.scene.noiseSeed;
  for (std::size_t l = 0; l < in.weights.size(); ++l) {
    Image& img = out.shots[l].image;
    std::atomic<std::size_t> draws{0}, written{0};
    parallelFor(static_cast<std::size_t>(img.height), [&](std::size_t y0, std::size_t y1) {
      std::size_t localDraws = 0, localWritten = 0;
      for (std::size_t y = y0; y < y1; ++y) {
        std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + l * 1000003 + y);
        std::normal_distribution<double> gauss(0.0, 1.0);
        for (std::size_t x = 0; x < static_cast<std::size_t>(img.width); ++x)
          for (int c = 0; c < 3; ++c) {
            float& v = img.at(y * static_cast<std::size_t>(img.width) + x, c);
            const double electrons = std::max(0.0, static_cast<double>(v)) * well;
            double e = electrons <= 0 ? 0.0  // Poisson(0) is 0; the distribution needs a mean > 0
                       : electrons < 30
                           ? static_cast<double>(std::poisson_distribution<long>(electrons)(rng))
                           : electrons + std::sqrt(electrons) * gauss(rng);
            e += read * gauss(rng);
            localDraws += electrons > 0 ? 2 : 1;
            v = static_cast<float>(e / well);
          }
        localWritten += static_cast<std::size_t>(img.width);
      }
      draws += localDraws;
      written += localWritten;
    });
    out.counters.noiseDraws += draws;
    counted(out, Effect::Noise, written);
  }
}

// Saturation at full scale (counted per shot), negatives clipped to 0.
void clipping(const EffectInput& in, SimResult& out) {
  const std::size_t n = in.subject.pixelCount();
  for (auto& shot : out.shots) {
    std::size_t written = 0;
    for (std::size_t p = 0; p < n; ++p, ++written) {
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
    counted(out, Effect::Clipping, written);
  }
}

// DG = (wb · linear)^γ, the paper's camera model (Appendix A, Eq. 5) and the rig profile's
// convention, so the same γ encodes here and decodes in the fit.
// γ = 1 with unit gains still runs: it clips negatives (noise without clipping leaves some).
void response(const EffectInput& in, SimResult& out) {
  const std::size_t n = in.subject.pixelCount();
  const SceneCamera& cam = in.scene.camera;
  for (auto& shot : out.shots) {
    std::size_t written = 0;
    for (std::size_t p = 0; p < n; ++p, ++written)
      for (int c = 0; c < 3; ++c) {
        float& v = shot.image.at(p, c);
        v = static_cast<float>(std::pow(std::max(0.0, cam.whiteBalance[c] * v), cam.gamma[c]));
      }
    counted(out, Effect::Response, written);
  }
}

void quantisation(const EffectInput& in, SimResult& out) {
  const double levels = std::pow(2.0, in.scene.camera.bitDepth) - 1;
  for (auto& shot : out.shots) {
    std::size_t values = 0;
    for (float& v : shot.image.pixels) {
      v = static_cast<float>(std::round(std::clamp(static_cast<double>(v), 0.0, 1.0) * levels) /
                             levels);
      ++values;
    }
    counted(out, Effect::Quantisation, values / static_cast<std::size_t>(shot.image.channels));
  }
}

}  // namespace

// 4 × 6 patches in the lower right corner (filling the frame when there is no skin in it: the
// chart shot), each rendered spectrally under each light.
void paintChart(const EffectInput& in, SimResult& out,
                const std::function<void(std::size_t pixels)>& shotDone) {
  const WavelengthGrid& g = in.model.grid();
  const int width = in.subject.width, height = in.subject.height;
  const auto& mask = in.maps.mask;
  const auto patches = resampleAll(loadBuiltin("colorchecker-ohta"), g);
  const bool chartOnly = std::none_of(mask.begin(), mask.end(), [](float v) { return v >= 0.5f; });
  const int cell = chartOnly ? std::max(2, std::min(width * 2 / 13, height * 2 / 9))
                             : std::max(2, std::min(width, height) / 24);
  const int x0 = chartOnly ? (width - 6 * cell) / 2 : width - 6 * cell - cell / 2;
  const int y0 = chartOnly ? (height - 4 * cell) / 2 : height - 4 * cell - cell / 2;
  if (x0 < 0 || y0 < 0) fail("the image is too small for a ColorChecker");
  for (std::size_t l = 0; l < in.weights.size(); ++l) {
    std::size_t written = 0;
    for (int i = 0; i < 24; ++i) {
      const Eigen::Map<const Eigen::VectorXd> rv(patches[static_cast<std::size_t>(i)].values.data(),
                                                 static_cast<Eigen::Index>(g.size()));
      const Eigen::Vector3d v = in.weights[l] * rv;
      const int px = x0 + (i % 6) * cell, py = y0 + (i / 6) * cell;
      for (int y = py; y < py + cell; ++y)
        for (int x = px; x < px + cell; ++x) {
          const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                                static_cast<std::size_t>(x);
          const bool border = x - px < std::max(1, cell / 8) || y - py < std::max(1, cell / 8);
          for (int c = 0; c < 3; ++c)
            out.shots[l].image.at(p, c) = border ? 0.0f : static_cast<float>(v[c]);
          out.truth.channel("mask")[p] = 0;
          ++written;
        }
    }
    shotDone(written);
  }
  out.chart = {{"x", x0},   {"y", y0},      {"cell", cell},
               {"rows", 4}, {"columns", 6}, {"reflectances", "colorchecker-ohta"}};
}

namespace {

void colorChecker(const EffectInput& in, SimResult& out) {
  paintChart(in, out, [&](std::size_t pixels) { counted(out, Effect::ColorChecker, pixels); });
}

}  // namespace

EffectStep effectStep(Effect e) {
  switch (e) {
    case Effect::Subsurface:
      return subsurface;
    case Effect::Specular:
      return specular;
    case Effect::Shading:
      return shading;
    case Effect::AmbientOcclusion:
      return ambientOcclusion;
    case Effect::ColorChecker:
      return colorChecker;
    case Effect::Defocus:
      return defocus;
    case Effect::Vignetting:
      return vignetting;
    case Effect::Noise:
      return noise;
    case Effect::Clipping:
      return clipping;
    case Effect::Response:
      return response;
    case Effect::Quantisation:
      return quantisation;
  }
  fail("unknown simulator effect ", static_cast<int>(e));
}

}  // namespace skin::sim_detail
