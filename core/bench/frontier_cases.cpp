// Bench: the fit's accuracy frontier (issue "accuracy frontier"): every estimator and setting on
// the clean and the noisy capture pair of the synthetic subject, its time beside its parameter
// and reconstruction error, and which are Pareto-optimal in (time, W27 ΔE00 median).
#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include "core/bench/bench.h"
#include "core/bench/fit_pairs.h"
#include "core/color/conversions.h"
#include "core/fit/accuracy.h"
#include "core/fit/fit.h"
#include "core/nn/cascade.h"
#include "core/sim/simulate.h"
#include "core/sim/subject.h"
#include "core/util/error.h"

namespace skin::bench {
namespace {

struct FrontierPair {
  std::string noise;  // "none" | "camera"
  MapBundle truth;
  CapturePair pair;
  std::shared_ptr<const NnCascade> cascade;  // trained for this pair's noise
  double trainingSeconds = 0;
};

struct FrontierBench {
  int w = 0;
  SkinModel model;
  RigProfile rig;
  Lut lut;     // the default LUT
  Lut interp;  // interp's (kInterpLutBins)
  std::shared_ptr<const PreparedLutSearch> lutSearch, interpSearch;
  std::shared_ptr<const NnCascade> cleanCascade;
  Spectrum w27;
  double whiteLevel = 0.7;
};

// A setting of the frontier: a method, its options, and how it is named in the table.
struct Setting {
  std::string label;
  FitMethod method = FitMethod::Lut;
  bool cascade = false;  // starts from (or is) the pair's cascade
  int iterations = 20;
  Interpolation interpolation = Interpolation::Cubic;
  bool defaultLut = false;  // interp on the default LUT instead of its own
  int spatial = 0;          // > 0: the shots smoothed first, with this radius
};

std::vector<Setting> settings() {
  const int kSpatial = SpatialOptions{}.radius;
  return {
      {"lut", FitMethod::Lut, false, 0},
      {"interp 2 it", FitMethod::Interp, false, 2},
      {"interp 5 it", FitMethod::Interp, false, 5},
      {"interp 20 it", FitMethod::Interp, false, 20},
      {"interp linear 5 it", FitMethod::Interp, false, 5, Interpolation::Linear},
      {"interp, default LUT, 5 it", FitMethod::Interp, false, 5, Interpolation::Cubic, true},
      {"interp, default LUT, 20 it", FitMethod::Interp, false, 20, Interpolation::Cubic, true},
      {"nn", FitMethod::Nn, true, 0},
      {"nn + interp 2 it", FitMethod::Interp, true, 2},
      {"nn + interp 5 it", FitMethod::Interp, true, 5},
      {"nn + interp 20 it", FitMethod::Interp, true, 20},
      {"spatial r2 + lut", FitMethod::Lut, false, 0, Interpolation::Cubic, false, 2},
      {"spatial + lut", FitMethod::Lut, false, 0, Interpolation::Cubic, false, kSpatial},
      {"spatial + interp 5 it", FitMethod::Interp, false, 5, Interpolation::Cubic, false, kSpatial},
      {"spatial + nn + interp 5 it", FitMethod::Interp, true, 5, Interpolation::Cubic, false,
       kSpatial}};
}

std::shared_ptr<const NnCascade> trainFor(const FrontierBench& b, bool noise, const Options& opt,
                                          double& seconds) {
  NnTrainOptions to;
  to.samples = opt.quick ? 3000 : 20000;
  to.train.epochs = opt.quick ? 30 : 300;
  if (!noise) to.noise = {0, 0};
  if (opt.log)
    opt.log(std::string("fit.frontier: training a cascade ") +
            (noise ? "for camera noise" : "for clean shots"));
  NnCascade c;
  // One training per pair: minutes in the full bench, recorded as a single run.
  seconds = wallSeconds([&] { c = trainCascade(b.model, b.rig, b.lut, to); });
  return std::make_shared<const NnCascade>(std::move(c));
}

Result runSetting(const FrontierBench& b, const FrontierPair& p, const Setting& s,
                  const Options& opt) {
  FitOptions o;
  o.pixels.whiteLevel = b.whiteLevel;
  o.method = s.method;
  if (s.iterations > 0) o.refineIterations = s.iterations;
  // Smoothed shots carry less noise than the pair's cascade was trained for: start from the
  // clean-trained one (interp refines the start anyway).
  if (s.cascade) o.network = s.spatial > 0 ? b.cleanCascade : p.cascade;
  o.spatial.enabled = s.spatial > 0;
  if (s.spatial > 0) o.spatial.radius = s.spatial;
  o.interpolation = s.interpolation;
  const bool ownLut = s.method == FitMethod::Interp && !s.defaultLut;
  const Lut& lut = ownLut ? b.interp : b.lut;
  if (s.method != FitMethod::Nn) o.prepared = ownLut ? b.interpSearch : b.lutSearch;
  if (opt.log) opt.log("fit.frontier: " + s.label + ", noise " + p.noise);
  FitResult r;
  std::vector<double> times;
  const double t = medianSeconds(
      opt,
      [&] { r = fitImages(b.model, b.rig, lut, p.pair.broadband, &p.pair.blueMix, nullptr, o); },
      true, &times);
  nlohmann::json acc = parameterErrors(r.maps, p.truth);
  acc["reconstruction_w27_delta_e00"] = reconstructionError(b.model, r.maps, p.truth, b.w27);
  acc["residual_delta_e00_median"] = r.stats.residualMedian;
  nlohmann::json extra = {{"runs", times.size()},
                          {"runs_seconds", times},
                          {"outside_gamut_pixels", r.stats.outsideGamut},
                          {"search_fallback_pixels", r.stats.searchFallbacks}};
  if (s.cascade) extra["cascade_training_seconds"] = p.trainingSeconds;
  return {
      "fit.frontier",
      {{"setting", s.label},
       {"method", fitMethodName(s.method)},
       {"start", s.cascade ? "nn" : "lut"},
       {"spatial_radius", s.spatial},
       {"iterations", s.iterations},
       {"interpolation", s.method == FitMethod::Interp ? interpolationName(s.interpolation) : "-"},
       {"input_noise", p.noise},
       {"image", {b.w, b.w}},
       {"lut_bins", lut.info()["bins"]}},
      acc,
      t,
      extra};
}

// Marks each result of one pair Pareto-optimal when no other is at least as fast and at least as
// accurate (W27 ΔE00 median) and strictly better in one of them.
void markPareto(std::vector<Result>& rs) {
  auto err = [](const Result& r) {
    return r.accuracy["reconstruction_w27_delta_e00"]["median"].get<double>();
  };
  for (Result& a : rs) {
    bool dominated = false;
    for (const Result& b : rs)
      if (&a != &b && b.seconds <= a.seconds && err(b) <= err(a) &&
          (b.seconds < a.seconds || err(b) < err(a)))
        dominated = true;
    a.extra["pareto"] = !dominated;
  }
}

std::vector<Result> frontier(const Options& opt) {
  FrontierBench b;
  b.w = opt.quick ? 256 : 2048;
  if (opt.log) opt.log("fit.frontier: the LED-sphere LUT (cached)");
  b.lut = cachedLut(b.model, makeLutCondition("led-sphere", b.rig, b.model.grid()), {});
  b.w27 = b.rig.ledSpectrum("W27", b.model.grid());
  LutBuildOptions interpBins;
  interpBins.bins = kInterpLutBins;
  b.interp = cachedLut(b.model, makeLutCondition("led-sphere", b.rig, b.model.grid()), interpBins);
  FitOptions searchOptions;
  searchOptions.pixels.whiteLevel = b.whiteLevel;
  b.lutSearch = prepareLutSearch(b.lut, searchOptions);
  b.interpSearch = prepareLutSearch(b.interp, searchOptions);
  FrontierPair clean{"none", syntheticFitSubject(b.w), {}, nullptr, 0};
  if (opt.log) opt.log("fit.frontier: rendering the capture pair");
  clean.pair = renderCapturePair(b.model, b.rig, clean.truth, b.whiteLevel);
  FrontierPair noisy{"camera", clean.truth, withCameraNoise(clean.pair, b.whiteLevel, {}), nullptr,
                     0};
  clean.cascade = trainFor(b, false, opt, clean.trainingSeconds);
  noisy.cascade = trainFor(b, true, opt, noisy.trainingSeconds);
  b.cleanCascade = clean.cascade;
  std::vector<Result> out;
  for (const FrontierPair* p : {&clean, &noisy}) {
    std::vector<Result> rs;
    for (const Setting& s : settings()) rs.push_back(runSetting(b, *p, s, opt));
    markPareto(rs);
    out.insert(out.end(), rs.begin(), rs.end());
  }
  return out;
}

// The interpolated LUT as a forward model: its colours against the tabulated model's (what the
// LUT's entries were computed with) at random parameters inside the box, by LUT size and
// interpolation order, beside the time of one evaluation with its derivatives.
std::vector<Result> interpolationError(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  const LutCondition cond = makeLutCondition("led-sphere", rig, model.grid());
  const TabulatedSkinModel fast(model);
  const auto& c = model.config();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  const int samples = opt.quick ? 500 : 5000;
  std::vector<std::array<double, 4>> points(static_cast<std::size_t>(samples));
  std::vector<std::array<double, 4>> exact(points.size());
  std::vector<double> r(model.grid().size());
  std::vector<float> f(cond.features.size());
  const double lo[4] = {std::cbrt(c.cm.min), c.betam.min, std::cbrt(c.ch.min), c.che.min};
  const double hi[4] = {std::cbrt(c.cm.max), c.betam.max, std::cbrt(c.ch.max), c.che.max};
  for (std::size_t i = 0; i < points.size(); ++i) {
    for (int a = 0; a < 4; ++a)
      points[i][static_cast<std::size_t>(a)] = lo[a] + u(rng) * (hi[a] - lo[a]);
    fast.reflectance(InterpolatedLut::parameters(points[i]), r);
    cond.evaluate(r, f);
    exact[i] = {f[0], f[1], f[2], f[3]};
  }
  std::vector<std::array<int, 4>> sizes = {
      {256, 10, 256, 4}, {256, 20, 256, 8}, {128, 20, 128, 8}, {96, 24, 96, 12}, {64, 32, 64, 16}};
  if (opt.quick) sizes = {{64, 10, 64, 4}, {64, 20, 64, 8}};
  std::vector<Result> out;
  for (const auto& bins : sizes) {
    LutBuildOptions lo2;
    lo2.bins = bins;
    if (opt.log) opt.log("fit.interp-model: the LUT " + nlohmann::json(bins).dump() + " (cached)");
    const Lut lut = cachedLut(model, cond, lo2);
    for (Interpolation order : {Interpolation::Linear, Interpolation::Cubic}) {
      const InterpolatedLut m(lut, 4, {1, 1, 1, 1}, order);
      std::vector<double> de(points.size()), blue(points.size());
      for (std::size_t i = 0; i < points.size(); ++i) {
        double v[4];
        m.evaluate(points[i], v, nullptr);
        de[i] = deltaE2000(Vec3(v[0], v[1], v[2]), Vec3(exact[i][0], exact[i][1], exact[i][2]));
        blue[i] = std::abs(v[3] - exact[i][3]);
      }
      double sink = 0;
      const double t = medianSeconds(opt, [&] {
        double v[4], J[16];
        for (const auto& x : points) {
          m.evaluate(x, v, J);
          sink += v[0] + J[5];
        }
      });
      auto stats = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return nlohmann::json{{"median", v[v.size() / 2]},
                              {"p95", v[static_cast<std::size_t>(0.95 * double(v.size() - 1))]},
                              {"max", v.back()}};
      };
      out.push_back({"fit.interp-model",
                     {{"lut_bins", bins}, {"interpolation", interpolationName(order)}},
                     {{"delta_e00", stats(de)}, {"blue_abs", stats(blue)}},
                     t / static_cast<double>(points.size()),
                     {{"per", "evaluation with derivatives"},
                      {"runs", timedRuns(opt)},
                      {"samples", samples},
                      {"checksum", sink != 0}}});
    }
  }
  return out;
}

// The simulator's face with and without its camera noise: the cube-root errors of Cm and Ch over
// the face, separately on its freckles and moles (within 2σ of their centres) and on the smooth
// skin away from them (beyond 3σ), and how much of each freckle's and mole's Cm contrast against
// its surroundings (the ring 3σ-5σ) the fit keeps: smoothing must not buy its accuracy by
// blurring real detail.
struct FaceRegions {
  std::vector<std::uint8_t> feature, smooth;
  std::vector<SubjectFeature> spots;
};

FaceRegions faceRegions(const SubjectSpec& spec, const MapBundle& truth) {
  FaceRegions r;
  r.feature.assign(truth.pixelCount(), 0);
  r.smooth.assign(truth.pixelCount(), 1);
  for (const SubjectFeature& f : subjectFeatures(spec))
    if (f.kind == FeatureKind::Spot || f.kind == FeatureKind::Mole) r.spots.push_back(f);
  for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
    const double x = static_cast<double>(p % static_cast<std::size_t>(truth.width)),
                 y = static_cast<double>(p / static_cast<std::size_t>(truth.width));
    if (truth.channel("mask")[p] < 0.5) {
      r.smooth[p] = 0;
      continue;
    }
    for (const SubjectFeature& f : r.spots) {
      const double d = std::hypot(x - f.x, y - f.y);
      if (d <= 2 * f.sigma) r.feature[p] = 1;
      if (d <= 3 * f.sigma) r.smooth[p] = 0;
    }
  }
  return r;
}

double cubeRootMae(const MapBundle& fit, const MapBundle& truth, const char* channel,
                   const std::vector<std::uint8_t>& region) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t p = 0; p < truth.pixelCount(); ++p)
    if (region[p] && fit.channel("mask")[p] > 0.5) {
      sum += std::abs(std::cbrt(fit.channel(channel)[p]) - std::cbrt(truth.channel(channel)[p]));
      ++n;
    }
  return n ? sum / static_cast<double>(n) : 0.0;
}

// Median over the freckles and moles of fitted ∛Cm contrast ÷ true contrast (centre minus the
// mean of the ring 3σ-5σ).
double keptContrast(const MapBundle& fit, const MapBundle& truth, const FaceRegions& r) {
  std::vector<double> ratios;
  const int w = truth.width, h = truth.height;
  auto cubeRootAt = [](const MapBundle& m, std::size_t p) { return std::cbrt(m.channel("Cm")[p]); };
  for (const SubjectFeature& f : r.spots) {
    const int cx = static_cast<int>(std::lround(f.x)), cy = static_cast<int>(std::lround(f.y));
    if (cx < 0 || cy < 0 || cx >= w || cy >= h) continue;
    const std::size_t centre = static_cast<std::size_t>(cy * w + cx);
    if (fit.channel("mask")[centre] < 0.5) continue;
    double ringFit = 0, ringTruth = 0;
    int n = 0;
    const int reach = static_cast<int>(std::ceil(5 * f.sigma));
    for (int y = std::max(0, cy - reach); y <= std::min(h - 1, cy + reach); ++y)
      for (int x = std::max(0, cx - reach); x <= std::min(w - 1, cx + reach); ++x) {
        const double d = std::hypot(x - f.x, y - f.y);
        const std::size_t p = static_cast<std::size_t>(y * w + x);
        if (d < 3 * f.sigma || d > 5 * f.sigma || fit.channel("mask")[p] < 0.5) continue;
        ringFit += cubeRootAt(fit, p);
        ringTruth += cubeRootAt(truth, p);
        ++n;
      }
    if (n == 0) continue;
    const double truthContrast = cubeRootAt(truth, centre) - ringTruth / n;
    if (std::abs(truthContrast) < 0.02) continue;  // too faint to measure against the noise
    ratios.push_back((cubeRootAt(fit, centre) - ringFit / n) / truthContrast);
  }
  return median(ratios);
}

std::vector<Result> noisyFace(const Options& opt) {
  const SkinModel model;
  Scene scene;
  scene.subject.kind = "face";
  scene.subject.width = scene.subject.height = 192;
  scene.subject.seed = 11;
  Lut lut = cachedLut(model, makeLutCondition("led-sphere", scene.rig, model.grid()), {});
  LutBuildOptions interpBins;
  interpBins.bins = kInterpLutBins;
  Lut interp =
      cachedLut(model, makeLutCondition("led-sphere", scene.rig, model.grid()), interpBins);
  std::vector<Result> out;
  for (bool noise : {false, true}) {
    if (noise) scene.effects.insert(Effect::Noise);
    if (opt.log)
      opt.log(std::string("fit.noisy-face: simulating the face") + (noise ? ", noise" : ""));
    const SimResult sim = simulate(scene, model);
    const FaceRegions regions = faceRegions(scene.subject, sim.truth);
    std::vector<std::uint8_t> face(sim.truth.pixelCount());
    for (std::size_t p = 0; p < face.size(); ++p) face[p] = sim.truth.channel("mask")[p] > 0.5;
    struct Variant {
      std::string label;
      FitMethod method;
      bool spatial;
    };
    for (const Variant& v :
         {Variant{"lut", FitMethod::Lut, false}, Variant{"interp", FitMethod::Interp, false},
          Variant{"spatial + lut", FitMethod::Lut, true},
          Variant{"spatial + interp", FitMethod::Interp, true}}) {
      FitOptions o;
      o.pixels.whiteLevel = scene.camera.whiteLevel;
      o.method = v.method;
      o.spatial.enabled = v.spatial;
      const Lut& used = v.method == FitMethod::Interp ? interp : lut;
      FitResult r;
      const double t = medianSeconds(opt, [&] {
        r = fitImages(model, scene.rig, used, sim.shots[0].image, &sim.shots[1].image, nullptr, o);
      });
      nlohmann::json acc = {
          {"cube_root_cm_mae", cubeRootMae(r.maps, sim.truth, "Cm", face)},
          {"cube_root_ch_mae", cubeRootMae(r.maps, sim.truth, "Ch", face)},
          {"betam_mae_face",
           [&] {
             double s = 0;
             std::size_t n = 0;
             for (std::size_t p = 0; p < face.size(); ++p)
               if (face[p] && r.maps.channel("mask")[p] > 0.5) {
                 s += std::abs(r.maps.channel("betam")[p] - sim.truth.channel("betam")[p]);
                 ++n;
               }
             return n ? s / static_cast<double>(n) : 0.0;
           }()},
          {"features",
           {{"cube_root_cm_mae", cubeRootMae(r.maps, sim.truth, "Cm", regions.feature)},
            {"cube_root_ch_mae", cubeRootMae(r.maps, sim.truth, "Ch", regions.feature)}}},
          {"smooth_skin",
           {{"cube_root_cm_mae", cubeRootMae(r.maps, sim.truth, "Cm", regions.smooth)},
            {"cube_root_ch_mae", cubeRootMae(r.maps, sim.truth, "Ch", regions.smooth)}}},
          {"kept_cm_contrast", keptContrast(r.maps, sim.truth, regions)}};
      out.push_back({"fit.noisy-face",
                     {{"setting", v.label},
                      {"noise", noise ? "camera" : "none"},
                      {"image", {192, 192}},
                      {"lut_bins", used.info()["bins"]}},
                     acc,
                     t,
                     {{"freckles_and_moles", regions.spots.size()}, {"runs", timedRuns(opt)}}});
    }
  }
  return out;
}

}  // namespace

std::vector<Case> frontierCases() {
  return {{"fit.frontier",
           "every fit method and setting on the clean and the noisy 2048^2 pair: time, "
           "parameter MAE and W27 dE00, Pareto-optimal ones marked",
           frontier},
          {"fit.interp-model",
           "the interpolated LUT against the model at random parameters, by LUT size and "
           "interpolation order; seconds per evaluation",
           interpolationError},
          {"fit.noisy-face",
           "the simulator's 192^2 face with and without camera noise: cube-root Cm/Ch errors on "
           "freckles and moles and on smooth skin, and the Cm contrast the fit keeps",
           noisyFace}};
}

}  // namespace skin::bench
