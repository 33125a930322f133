// Bench: what the simulator's choices cost (issue "synthetic subjects and a capture simulator"):
// the radiance method's accuracy against time, each effect alone against none, the 2048² target
// with noise and response, and the end-to-end accuracy of the fit with and without subsurface
// scattering.
#include <chrono>
#include <cmath>

#include "core/bench/bench.h"
#include "core/fit/fit.h"
#include "core/lut/lut.h"
#include "core/maps/maps_ops.h"
#include "core/sim/simulate.h"

namespace skin::bench {
namespace {

Scene pairScene(int size) {
  Scene s;
  s.subject.width = s.subject.height = size;
  s.lighting = "capture-pair";
  return s;
}

std::vector<Result> renderMethods(const Options& opt) {
  const int w = opt.quick ? 128 : 512;
  const SkinModel model;
  const Scene base = pairScene(w);
  const MapBundle subject = makeSubject(base.subject);
  Scene exact = base;
  exact.renderMethod = "exact";
  SimResult reference;
  const double tExact = wallSeconds([&] { reference = simulate(exact, model, subject); });
  std::vector<Result> out;
  out.push_back({"sim.render-method",
                 {{"method", "exact"}, {"image", {w, w}}},
                 {{"abs_error_max", 0.0}},
                 tExact,
                 {{"spectral_evaluations", reference.counters.spectralEvaluations}}});
  for (const std::array<int, 4> bins : std::vector<std::array<int, 4>>{
           {32, 10, 32, 4}, {64, 10, 64, 4}, {128, 10, 128, 4}, {64, 20, 64, 8}}) {
    Scene s = base;
    s.renderLutBins = bins;
    SimResult r;
    const double t = wallSeconds([&] { r = simulate(s, model, subject); });
    double worst = 0, sum = 0;
    std::size_t count = 0;
    for (std::size_t l = 0; l < r.shots.size(); ++l)
      for (std::size_t i = 0; i < r.shots[l].image.pixels.size(); ++i) {
        const double ref = reference.shots[l].image.pixels[i];
        if (ref <= 0) continue;
        const double e = std::abs(r.shots[l].image.pixels[i] - ref) / ref;
        worst = std::max(worst, e);
        sum += e;
        ++count;
      }
    if (opt.log) opt.log("sim.render-method: lut " + std::to_string(bins[0]));
    out.push_back({"sim.render-method",
                   {{"method", "lut"}, {"lut_bins", bins}, {"image", {w, w}}},
                   {{"relative_error_max", worst}, {"relative_error_mean", sum / count}},
                   t,
                   {{"spectral_evaluations", r.counters.spectralEvaluations}}});
  }
  return out;
}

std::vector<Result> effectsAlone(const Options& opt) {
  const int w = opt.quick ? 256 : 1024;
  const SkinModel model;
  Scene base = pairScene(w);
  base.camera.gamma = {2.2, 2.2, 2.2};  // used only where `response` runs
  const MapBundle subject = makeSubject(base.subject);
  SimResult none;
  const double tNone = wallSeconds([&] { none = simulate(base, model, subject); });
  std::vector<Result> out;
  out.push_back({"sim.effects",
                 {{"effect", "none"}, {"image", {w, w}}},
                 {{"mean_abs_change", 0.0}},
                 tNone,
                 {{"effect_buffer_mib", 0.0}}});
  for (Effect e : effectOrder()) {
    Scene s = base;
    s.effects = {e};
    SimResult r;
    const double t = wallSeconds([&] { r = simulate(s, model, subject); });
    double change = 0;
    for (std::size_t i = 0; i < r.shots[0].image.pixels.size(); ++i)
      change += std::abs(r.shots[0].image.pixels[i] - none.shots[0].image.pixels[i]);
    if (opt.log) opt.log("sim.effects: " + std::string(effectName(e)));
    out.push_back(
        {"sim.effects",
         {{"effect", effectName(e)}, {"image", {w, w}}},
         {{"mean_abs_change", change / static_cast<double>(r.shots[0].image.pixels.size())}},
         t,
         {{"effect_buffer_mib", static_cast<double>(r.counters.effectBufferBytes) / (1 << 20)},
          {"extra_seconds", t - tNone}}});
  }
  return out;
}

std::vector<Result> target(const Options& opt) {
  const int w = opt.quick ? 512 : 2048;
  const SkinModel model;
  Scene s = pairScene(w);
  s.effects = {Effect::Noise, Effect::Response, Effect::Clipping, Effect::Quantisation};
  s.camera.gamma = {2.2, 2.2, 2.2};
  const MapBundle subject = makeSubject(s.subject);
  std::vector<Result> out;
  for (const char* method : {"lut", "exact"}) {
    s.renderMethod = method;
    SimResult r;
    const double t = wallSeconds([&] { r = simulate(s, model, subject); });
    if (opt.log) opt.log(std::string("sim.capture-pair: ") + method);
    out.push_back({"sim.capture-pair",
                   {{"image", {w, w}},
                    {"effects", "noise,clipping,response,quantisation"},
                    {"method", method}},
                   {{"clipped_pixels", r.shots[0].clippedPixels + r.shots[1].clippedPixels}},
                   t,
                   {{"target_seconds", 3.0}, {"subject_excluded", true}}});
  }
  return out;
}

// Subject → capture pair → fit → maps and reconstructions under W27 against the truth.
std::vector<Result> endToEnd(const Options& opt) {
  const int w = opt.quick ? 128 : 512;
  const SkinModel model;
  const RigProfile rig;
  const Lut lut = buildLut(model, makeLutCondition("led-sphere", rig, model.grid()), {});
  const Spectrum w27 = rig.ledSpectrum("W27", model.grid());
  std::vector<Result> out;
  for (const bool sss : {false, true}) {
    Scene s = pairScene(w);
    if (sss) s.effects = {Effect::Subsurface};
    const SimResult r = simulate(s, model);
    for (FitMode mode : {FitMode::Joint, FitMode::Broadband}) {
      FitOptions o;
      o.mode = mode;
      o.pixels.whiteLevel = s.camera.whiteLevel;
      FitResult fit;
      const double t = wallSeconds([&] {
        fit = fitImages(model, rig, lut, r.shots[0].image, &r.shots[1].image, nullptr, o);
      });
      nlohmann::json acc;
      for (const char* ch : {"Cm", "betam", "Ch", "Che"}) {
        double sum = 0;
        std::size_t count = 0;
        for (std::size_t p = 0; p < r.truth.pixelCount(); ++p) {
          if (r.truth.channel("mask")[p] < 0.5f || fit.maps.channel("mask")[p] < 0.5f) continue;
          sum += std::abs(fit.maps.channel(ch)[p] - r.truth.channel(ch)[p]);
          ++count;
        }
        acc[std::string(ch) + "_mae"] = count ? sum / count : 0.0;
      }
      const Image skin = channelImage(r.truth, "mask");  // skin pixels only, not the background
      const CompareStats cs =
          compareImages(reconstructAlbedo(model, fit.maps, w27), InputEncoding::Linear,
                        reconstructAlbedo(model, r.truth, w27), InputEncoding::Linear, &skin);
      acc["reconstruction_w27_delta_e00"] = {{"median", cs.median}, {"p95", cs.p95}};
      if (opt.log)
        opt.log(std::string("sim.end-to-end: ") + (sss ? "sss " : "") +
                std::string(fitModeName(mode)));
      out.push_back(
          {"sim.end-to-end",
           {{"subject", "face"}, {"image", {w, w}}, {"sss", sss}, {"mode", fitModeName(mode)}},
           acc,
           t,
           {}});
    }
  }
  return out;
}

}  // namespace

std::vector<Case> simCases() {
  return {
      {"sim.render-method", "radiance per pixel against an interpolated camera-RGB LUT",
       renderMethods},
      {"sim.effects", "each simulator effect alone against none on a capture pair", effectsAlone},
      {"sim.capture-pair", "a 2048^2 capture pair with noise, clipping, response, quantisation",
       target},
      {"sim.end-to-end", "face -> capture pair -> fit: joint and broadband, with and without sss",
       endToEnd}};
}

}  // namespace skin::bench
