// Bench: what the rig calibrations cost (issue "Rig calibration"): chart detection against the
// known patch values, the response fit against noise, the D65 metamer per LED subset (Fig. 19),
// and illuminant recovery by the paper's genetic algorithm against the basis method, for a
// known camera and a Luther camera, on the D65 metamer (Fig. 11b) and harder lights.
#include <cmath>
#include <filesystem>

#include "core/bench/bench.h"
#include "core/calib/calibration.h"
#include "core/calib/chart.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "core/calib/response.h"
#include "core/color/colorimetry.h"
#include "core/sim/simulate.h"

namespace skin::bench {
namespace {

// A Luther camera: CSS = M · CMF with a positive, well-conditioned M (an LMS-like mix).
Eigen::Matrix<double, 3, Eigen::Dynamic> lutherCamera(const WavelengthGrid& g) {
  Mat3 M;
  M << 0.9, 0.35, -0.05, 0.15, 1.0, 0.0, 0.0, 0.05, 1.0;
  return M * colourMatching(g);
}

// Seven narrow LEDs (an Antera-like light): a spectrum the chart cannot pin down.
Spectrum sevenLeds(const WavelengthGrid& g) {
  Spectrum s{"seven LEDs", g, std::vector<double>(g.size(), 0.0)};
  const double peaks[7] = {450, 470, 500, 530, 590, 630, 660};
  for (double p : peaks) {
    const Spectrum l = ohnoLed(p, 22, g);
    for (std::size_t i = 0; i < g.size(); ++i) s.values[i] += l.values[i];
  }
  return s;
}

std::vector<Result> illuminantMethods(const Options& opt) {
  const WavelengthGrid g = IlluminantOptions{}.grid;
  const RigProfile rig;
  struct Light {
    std::string name;
    Spectrum spd;
  };
  std::vector<Light> lights = {{"d65-metamer", rig.broadbandSpectrum(g)}};
  if (!opt.quick) {
    lights.push_back({"A", loadIlluminant("A", g)});
    lights.push_back({"seven-leds", sevenLeds(g)});
  }
  const auto canon = cameraSensitivities(CameraModel::load(rig.camera, g));
  const auto luther = lutherCamera(g);
  std::vector<Result> out;
  for (const auto& light : lights)
    for (const std::string camera : {"luther", "canon-eos-200d"}) {
      const auto patches =
          renderChartPatches(light.spd, camera == "luther" ? luther : canon, {1, 1, 1}, 0.002, 7);
      for (const std::string method : {"basis", "ga"}) {
        IlluminantOptions o;
        o.method = method;
        o.camera = camera;
        if (opt.quick && method == "ga") o.generations = 100;
        IlluminantResult r;
        // The median of timedRuns(opt) recoveries (no warm-up: a GA run takes seconds).
        const double t = medianSeconds(
            opt, [&] { r = recoverIlluminant(patches, o); }, false);
        const IlluminantScore s = scoreIlluminant(r.spectrum, light.spd);
        if (opt.log) opt.log("calib.illuminant: " + light.name + " " + camera + " " + method);
        out.push_back(
            {"calib.illuminant",
             {{"light", light.name}, {"camera", camera}, {"method", method}, {"noise", 0.002}},
             {{"spectral_rmse", s.spectralRmse},
              {"xy_error", s.chromaticityError},
              {"chart_delta_e00_mean", s.meanDeltaE00},
              {"chart_delta_e00_max", s.maxDeltaE00},
              {"camera_rms_residual", r.rmsResidual}},
             t,
             {{"evaluations", r.evaluations},
              {"determinable_at_1_percent", r.determinableAt1Percent},
              {"runs", timedRuns(opt)}}});
      }
    }
  return out;
}

// The user's knobs: GA generations, basis size and smoothness.
std::vector<Result> illuminantBudget(const Options& opt) {
  const WavelengthGrid g = IlluminantOptions{}.grid;
  const RigProfile rig;
  const Spectrum truth = rig.broadbandSpectrum(g);
  const auto patches = renderChartPatches(truth, lutherCamera(g), {1, 1, 1}, 0.002, 7);
  std::vector<Result> out;
  auto run = [&](IlluminantOptions o, nlohmann::json params) {
    o.camera = "luther";
    IlluminantResult r;
    const double t = medianSeconds(
        opt, [&] { r = recoverIlluminant(patches, o); }, false);
    const IlluminantScore s = scoreIlluminant(r.spectrum, truth);
    params["light"] = "d65-metamer";
    out.push_back({"calib.illuminant-settings",
                   params,
                   {{"spectral_rmse", s.spectralRmse},
                    {"xy_error", s.chromaticityError},
                    {"chart_delta_e00_mean", s.meanDeltaE00}},
                   t,
                   {{"evaluations", r.evaluations}, {"runs", timedRuns(opt)}}});
  };
  for (int gens : opt.quick ? std::vector<int>{50, 200} : std::vector<int>{100, 400, 1600}) {
    IlluminantOptions o;
    o.method = "ga";
    o.generations = gens;
    run(o, {{"method", "ga"}, {"generations", gens}, {"population", o.population}});
  }
  for (int k : {10, 20, 36})
    for (double lambda : {1e-4, 1e-3, 1e-2}) {
      if (opt.quick && lambda != 1e-3) continue;
      IlluminantOptions o;
      o.method = "basis";
      o.basisSize = k;
      o.smoothness = lambda;
      run(o, {{"method", "basis"}, {"basis_size", k}, {"smoothness", lambda}});
    }
  return out;
}

std::vector<Result> metamerSubsets(const Options& opt) {
  const RigProfile rig;
  MetamerOptions o;
  if (opt.quick) o.starts = 5;
  std::vector<Result> out;
  std::vector<MetamerResult> ranked;
  // The median of timedRuns(opt) rankings of every subset (no warm-up: one takes seconds).
  const double t = medianSeconds(
      opt, [&] { ranked = rankMetamerSubsets(rig, o); }, false);
  for (const auto& m : ranked) {
    std::string name;
    for (const auto& l : m.leds) name += (name.empty() ? "" : "+") + l;
    out.push_back(
        {"calib.metamer",
         {{"leds", name}, {"starts", o.starts}, {"weights", {o.cameraWeight, o.perceptualWeight}}},
         {{"delta_e00_mean", m.meanDeltaE00},
          {"delta_e00_max", m.maxDeltaE00},
          {"camera_rms", m.cameraRms},
          {"cct_kelvin", m.cctKelvin},
          {"starts_agreeing", m.startsAgreeing}},
         t / static_cast<double>(ranked.size()),
         {{"note", "time is the mean per subset of the median ranking time"},
          {"runs", timedRuns(opt)}}});
  }
  return out;
}

// Response fit on patch values rendered from the model itself, at several noise levels.
std::vector<Result> responseNoise(const Options& opt) {
  const RigProfile rig;
  const Vec3 gamma(0.45, 0.5, 0.55);
  const std::map<std::string, double> alpha = {{"W27", 1.3}, {"W40", 0.8},   {"W57", 1.0},
                                               {"Red", 0.6}, {"Green", 0.9}, {"Blue", 1.1}};
  std::vector<Result> out;
  for (double noise : {0.0, 0.002, 0.01}) {
    const std::vector<ResponseShot> shots = renderResponseShots(rig, gamma, alpha, noise, 3);
    ResponseFit fit;
    const int runs = timedRuns(opt, 5);
    const double secs = medianSeconds(runs, [&] { fit = fitResponse(shots, rig); });
    double gammaErr = (fit.gamma - gamma).cwiseAbs().maxCoeff(), alphaErr = 0;
    for (const auto& [led, a] : alpha)
      alphaErr = std::max(alphaErr, std::abs(fit.alpha[led] / a - 1));
    out.push_back({"calib.response",
                   {{"noise", noise}, {"shots", shots.size()}},
                   {{"gamma_error_max", gammaErr},
                    {"alpha_relative_error_max", alphaErr},
                    {"rms_log_residual", fit.rmsLogResidual}},
                   secs,
                   {{"points_used", fit.pointsUsed}, {"runs", runs}}});
  }
  return out;
}

// Chart detection and sampling on a simulated chart shot, against the known patch values.
std::vector<Result> chartDetection(const Options& opt) {
  std::vector<Result> out;
  for (const auto& size : opt.quick ? std::vector<std::array<int, 2>>{{480, 320}}
                                    : std::vector<std::array<int, 2>>{{480, 320}, {1920, 1280}}) {
    Scene clean;
    clean.lighting = "W57=1";
    clean.effects = {Effect::ColorChecker};
    clean.renderMethod = "exact";
    const SkinModel model;
    const MapBundle blank = MapBundle::create(size[0], size[1]);
    const SimResult truth = simulate(clean, model, blank);
    Scene noisy = clean;
    noisy.effects.insert(Effect::Noise);
    noisy.effects.insert(Effect::Defocus);
    const SimResult shot = simulate(noisy, model, blank);
    ChartSample sample;
    const double t = medianSeconds(opt, [&] { sample = detectChart(shot.shots[0].image); });
    // The truth: each patch's flat value in the noiseless render, at the patch centre.
    double worst = 0;
    const int cell = truth.chart["cell"], x0 = truth.chart["x"], y0 = truth.chart["y"];
    for (int i = 0; i < 24; ++i) {
      const std::size_t p = static_cast<std::size_t>(y0 + (i / 6) * cell + cell / 2) * size[0] +
                            static_cast<std::size_t>(x0 + (i % 6) * cell + cell / 2);
      for (int c = 0; c < 3; ++c) {
        const double ref = truth.shots[0].image.at(p, c);
        worst = std::max(worst, std::abs(sample.patches[static_cast<std::size_t>(i)].rgb[c] - ref) /
                                    std::max(ref, 1e-3));
      }
    }
    out.push_back({"calib.chart-detect",
                   {{"image", size}, {"effects", "noise,defocus"}},
                   {{"patch_relative_error_max", worst}, {"method", sample.method}},
                   t,
                   {{"runs", timedRuns(opt)}}});
  }
  return out;
}

}  // namespace

std::vector<Case> calibCases() {
  return {
      {"calib.chart-detect", "ColorChecker detection and patch sampling vs the known values",
       chartDetection},
      {"calib.response", "camera response γ and LED intensities α against noise", responseNoise},
      {"calib.metamer", "D65 metamer per LED subset (Fig. 19): ΔE00, camera error, time",
       metamerSubsets},
      {"calib.illuminant", "illuminant recovery: GA vs basis, Luther vs known camera",
       illuminantMethods},
      {"calib.illuminant-settings", "GA generations and basis size/smoothness vs accuracy",
       illuminantBudget}};
}

}  // namespace skin::bench
