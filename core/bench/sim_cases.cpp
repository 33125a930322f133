// Bench: what the simulator's choices cost (issue "synthetic subjects and a capture simulator"):
// the radiance method's accuracy against time, each effect alone against none, the subject's
// generation, the 2048² capture pair with the subject included, and the end-to-end accuracy of
// the fit with and without subsurface scattering. Every time is a median (bench.h).
#include <cmath>
#include <set>
#include <string>
#include <vector>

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

// What a simulation's counters say it did, for a row's extra.
nlohmann::json workOf(const SimResult& r) {
  return {{"spectral_evaluations", r.counters.spectralEvaluations},
          {"tabulated_models_built", r.counters.tabulatedModels}};
}

std::vector<Result> renderMethods(const Options& opt) {
  const int w = opt.quick ? 128 : 512;
  const SkinModel model;
  const Scene base = pairScene(w);
  const MapBundle subject = makeSubject(base.subject);
  Scene exact = base;
  exact.renderMethod = "exact";
  SimResult reference;
  const double tExact = medianSeconds(opt, [&] { reference = simulate(exact, model, subject); });
  std::vector<Result> out;
  out.push_back({"sim.render-method",
                 {{"method", "exact"}, {"image", {w, w}}},
                 {{"abs_error_max", 0.0}},
                 tExact,
                 workOf(reference)});
  for (const std::array<int, 4> bins : std::vector<std::array<int, 4>>{
           {32, 10, 32, 4}, {64, 10, 64, 4}, {128, 10, 128, 4}, {64, 20, 64, 8}}) {
    Scene s = base;
    s.renderLutBins = bins;
    SimResult r;
    const double t = medianSeconds(opt, [&] { r = simulate(s, model, subject); });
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
                   workOf(r)});
  }
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
  return out;
}

// Each effect alone on a given subject. An effect's own cost is the median time of its stage
// (SimResult::stageSeconds), not the difference of two whole runs, which noise can make negative.
std::vector<Result> effectsAlone(const Options& opt) {
  const int w = opt.quick ? 256 : 1024;
  const SkinModel model;
  Scene base = pairScene(w);
  base.camera.gamma = {2.2, 2.2, 2.2};  // used only where `response` runs
  const MapBundle subject = makeSubject(base.subject);
  SimResult none;
  const double tNone = medianSeconds(opt, [&] { none = simulate(base, model, subject); });
  std::vector<Result> out;
  out.push_back({"sim.effects",
                 {{"effect", "none"}, {"image", {w, w}}},
                 {{"mean_abs_change", 0.0}},
                 tNone,
                 {{"effect_seconds", 0.0}, {"effect_buffer_mib", 0.0}}});
  for (Effect e : effectOrder()) {
    const std::string name(effectName(e));
    Scene s = base;
    s.effects = {e};
    SimResult r;
    std::vector<double> stage;
    const double t = medianSeconds(opt, [&] {
      r = simulate(s, model, subject);
      stage.push_back(r.stageSeconds.at(name));
    });
    stage.erase(stage.begin());  // the warm-up call's
    double change = 0;
    for (std::size_t i = 0; i < r.shots[0].image.pixels.size(); ++i)
      change += std::abs(r.shots[0].image.pixels[i] - none.shots[0].image.pixels[i]);
    const auto pixels = r.counters.effectPixels.find(name);
    if (opt.log) opt.log("sim.effects: " + name);
    out.push_back(
        {"sim.effects",
         {{"effect", name}, {"image", {w, w}}},
         {{"mean_abs_change", change / static_cast<double>(r.shots[0].image.pixels.size())}},
         t,
         {{"effect_seconds", median(stage)},
          {"effect_pixels", pixels == r.counters.effectPixels.end() ? 0 : pixels->second},
          {"effect_buffer_mib", static_cast<double>(r.counters.effectBufferBytes) / (1 << 20)}}});
  }
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
  return out;
}

// The subject alone: its generation is part of every simulation of a generated subject.
std::vector<Result> subjectAlone(const Options& opt) {
  const int w = opt.quick ? 256 : 512;
  SubjectSpec spec;
  spec.width = spec.height = w;
  MapBundle subject;
  const double t = medianSeconds(opt, [&] { subject = makeSubject(spec); });
  std::size_t skin = 0;
  for (float m : subject.channel("mask")) skin += m >= 0.5f;
  if (opt.log) opt.log("sim.subject: face");
  return {{"sim.subject",
           {{"kind", spec.kind}, {"image", {w, w}}},
           {{"skin_pixels", skin}},
           t,
           {{"target_seconds", w == 512 ? nlohmann::json(0.1) : nlohmann::json(nullptr)},
            {"runs", timedRuns(opt)}}}};
}

// Face capture pairs from nothing: the subject's generation is inside the time (and reported on
// its own), as in `skinstudio simulate capture-pair`. No effects at 512², 1024² and 2048² (the
// target is the last), then the sensor effects at 2048² with either radiance method.
struct PairRow {
  int size;
  std::string method;
  std::set<Effect> effects;
};

std::vector<Result> target(const Options& opt) {
  const SkinModel model;
  std::vector<Result> out;
  const std::set<Effect> sensor = {Effect::Noise, Effect::Response, Effect::Clipping,
                                   Effect::Quantisation};
  const int big = opt.quick ? 256 : 2048;
  std::vector<PairRow> rows;
  if (!opt.quick) rows = {{512, "lut", {}}, {1024, "lut", {}}};
  rows.insert(rows.end(), {{big, "lut", {}}, {big, "lut", sensor}, {big, "exact", sensor}});
  for (const auto& [w, method, effects] : rows) {
    Scene s = pairScene(w);
    s.effects = effects;
    s.camera.gamma = {2.2, 2.2, 2.2};
    s.renderMethod = method;
    SimResult r;
    std::vector<double> subjectSeconds, radianceSeconds;
    // No warm-up: a 2048² run takes seconds, and its first run is as representative as any.
    const double t = medianSeconds(
        opt,
        [&] {
          r = simulate(s, model);
          subjectSeconds.push_back(r.stageSeconds.at("subject"));
          radianceSeconds.push_back(r.stageSeconds.at("radiance"));
        },
        false);
    const std::string list = effects.empty() ? "none" : "noise,clipping,response,quantisation";
    if (opt.log) opt.log("sim.capture-pair: " + method + " " + list);
    nlohmann::json extra = workOf(r);
    extra["target_seconds"] =
        effects.empty() && w == 2048 ? nlohmann::json(3.0) : nlohmann::json(nullptr);
    extra["subject_seconds"] = median(subjectSeconds);
    extra["radiance_seconds"] = median(radianceSeconds);
    out.push_back({"sim.capture-pair",
                   {{"image", {w, w}}, {"effects", list}, {"method", method}, {"subject", "face"}},
                   {{"clipped_pixels", r.shots[0].clippedPixels + r.shots[1].clippedPixels}},
                   t,
                   extra});
  }
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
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
      const double t = medianSeconds(opt, [&] {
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
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
  return out;
}

}  // namespace

std::vector<Case> simCases() {
  return {
      {"sim.render-method", "radiance per pixel against an interpolated camera-RGB LUT",
       renderMethods},
      {"sim.effects", "each simulator effect alone against none on a capture pair", effectsAlone},
      {"sim.subject", "generating a 512^2 face subject", subjectAlone},
      {"sim.capture-pair",
       "a 2048^2 face capture pair from nothing (subject included): no effects, and noise, "
       "clipping, response, quantisation",
       target},
      {"sim.end-to-end", "face -> capture pair -> fit: joint and broadband, with and without sss",
       endToEnd}};
}

}  // namespace skin::bench
