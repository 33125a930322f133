// Bench: what the skin model's accuracy costs in time (issue "skin model" §5).
#include <algorithm>
#include <cmath>
#include <random>

#include "core/bench/bench.h"
#include "core/color/colorimetry.h"
#include "core/lut/lut.h"
#include "core/skin/skin_model.h"

namespace skin::bench {
namespace {

// Random parameter sets, uniform in cube root for Cm and Ch (as the LUT axes), seeded.
std::vector<SkinParameters> randomParameters(const SkinModelConfig& c, std::size_t n,
                                             unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  auto cubeRoot = [&](const ParameterRange& r) {
    const double a = std::cbrt(r.min), b = std::cbrt(r.max), x = a + (b - a) * u(rng);
    return x * x * x;
  };
  std::vector<SkinParameters> out;
  for (std::size_t i = 0; i < n; ++i) {
    SkinParameters p;
    p.cm = cubeRoot(c.cm);
    p.betam = c.betam.min + (c.betam.max - c.betam.min) * u(rng);
    p.ch = cubeRoot(c.ch);
    p.che = c.che.min + (c.che.max - c.che.min) * u(rng);
    out.push_back(p);
  }
  return out;
}

nlohmann::json percentiles(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  };
  return {{"median", at(0.5)}, {"p95", at(0.95)}, {"max", v.back()}};
}

// (a) Pole count → error in R_total and time, over the skin media of the default model.
std::vector<Result> poles(const Options& opt) {
  const SkinModel model;
  const auto params = randomParameters(model.config(), opt.quick ? 20 : 100, 7);
  std::vector<std::pair<double, double>> media;  // (σa, σs') of the epidermis
  for (const auto& p : params)
    for (std::size_t i = 0; i < model.grid().size(); i += 4)
      media.emplace_back(model.epidermisAbsorption(p, i), model.epidermalScattering()[i]);
  const double a0 = boundaryA(1.4);
  auto run = [&](const PoleOptions& o, std::vector<SlabTotals>& out) {
    out.resize(media.size());
    for (std::size_t k = 0; k < media.size(); ++k)
      out[k] = multipoleTotals({media[k].first, media[k].second}, 0.33, a0, 1.0, o);
  };
  std::vector<SlabTotals> reference;
  PoleOptions ref;
  ref.mode = PoleMode::Fixed;
  ref.pairs = 20000;
  run(ref, reference);
  std::vector<Result> results;
  std::vector<std::pair<std::string, PoleOptions>> variants;
  for (int n : {0, 1, 2, 5, 10, 50}) {
    PoleOptions o;
    o.mode = PoleMode::Fixed;
    o.pairs = n;
    variants.push_back({"fixed", o});
  }
  PoleOptions adaptive;
  adaptive.mode = PoleMode::Adaptive;
  variants.push_back({"adaptive", adaptive});
  variants.push_back({"infinite (closed form)", PoleOptions{}});
  for (const auto& variant : variants) {
    // Named, not a structured binding: clang 14 cannot capture bindings in a lambda.
    const std::string& name = variant.first;
    const PoleOptions& o = variant.second;
    std::vector<SlabTotals> got;
    const double seconds = medianSeconds(opt.quick ? 3 : 5, [&] { run(o, got); });  // µs each
    double maxR = 0, maxT = 0;
    for (std::size_t k = 0; k < got.size(); ++k) {
      maxR = std::max(maxR, std::abs(got[k].R - reference[k].R));
      maxT = std::max(maxT, std::abs(got[k].T - reference[k].T));
    }
    nlohmann::json varied = {{"mode", name}, {"slabs", media.size()}};
    if (o.mode == PoleMode::Fixed) varied["pairs"] = o.pairs;
    results.push_back(
        {"model.poles",
         varied,
         {{"R_abs_error_max", maxR}, {"T_abs_error_max", maxT}, {"reference", "20000 pairs"}},
         seconds / static_cast<double>(media.size()),
         {{"unit", "seconds per slab"}, {"runs", opt.quick ? 3 : 5}}});
  }
  return results;
}

// Single-spectrum evaluation: exact and tabulated epidermis.
std::vector<Result> spectrum(const Options& opt) {
  const SkinModel model;
  const TabulatedSkinModel table(model);
  const auto params = randomParameters(model.config(), 2000, 11);
  std::vector<double> r(model.grid().size()), t(model.grid().size());
  double maxErr = 0;
  for (const auto& p : params) {
    model.reflectance(p, r);
    table.reflectance(p, t);
    for (std::size_t i = 0; i < r.size(); ++i) maxErr = std::max(maxErr, std::abs(r[i] - t[i]));
  }
  const int runs = opt.quick ? 3 : 7;
  const double exact = medianSeconds(runs,
                                     [&] {
                                       for (const auto& p : params) model.reflectance(p, r);
                                     }) /
                       static_cast<double>(params.size());
  const double fast = medianSeconds(runs,
                                    [&] {
                                      for (const auto& p : params) table.reflectance(p, t);
                                    }) /
                      static_cast<double>(params.size());
  return {
      {"model.spectrum",
       {{"method", "exact"}, {"samples", model.grid().size()}},
       {{"reflectance_abs_error_max", 0.0}},
       exact,
       {{"target_seconds", 20e-6}, {"runs", runs}}},
      {"model.spectrum",
       {{"method", "tabulated epidermis (2048 per wavelength)"}, {"samples", model.grid().size()}},
       {{"reflectance_abs_error_max", maxErr}},
       fast,
       {{"target_seconds", 20e-6}, {"runs", runs}}}};
}

// (b) LUT bins → colour error of nearest entry and of interpolation against the continuous
// model, with build time and memory; the default 256x10x256x4 is the performance target.
std::vector<Result> lutBins(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  const LutCondition condition = makeLutCondition("led-sphere", rig, model.grid());
  const auto params = randomParameters(model.config(), opt.quick ? 300 : 2000, 13);
  std::vector<Vec3> truth;
  std::vector<double> r(model.grid().size());
  std::vector<float> f(condition.features.size());
  for (const auto& p : params) {
    model.reflectance(p, r);
    condition.evaluate(r, f);
    truth.emplace_back(f[0], f[1], f[2]);
  }
  std::vector<std::array<int, 4>> sizes = {
      {32, 5, 32, 2}, {64, 10, 64, 4}, {128, 10, 128, 4}, {256, 10, 256, 4}};
  if (!opt.quick) sizes.push_back({512, 10, 512, 4});
  std::vector<Result> results;
  for (const auto& bins : sizes) {
    if (opt.log)
      opt.log("model.lut-bins: " + std::to_string(bins[0]) + "x" + std::to_string(bins[1]) + "x" +
              std::to_string(bins[2]) + "x" + std::to_string(bins[3]));
    LutBuildOptions o;
    o.bins = bins;
    Lut lut;
    // One build of the 512-bin LUT (minutes); the median of three of the others.
    const int runs = opt.quick || bins[0] > 256 ? 1 : 3;
    const double seconds = medianSeconds(
        runs, [&] { lut = buildLut(model, condition, o); }, false);
    std::vector<double> nearestDe, interpDe;
    for (std::size_t k = 0; k < params.size(); ++k) {
      const auto n = lut.featuresAt(lut.nearestEntry(params[k]));
      nearestDe.push_back(deltaE2000(Vec3(n[0], n[1], n[2]), truth[k]));
      const auto v = lut.interpolate(params[k]);
      interpDe.push_back(deltaE2000(Vec3(v[0], v[1], v[2]), truth[k]));
    }
    results.push_back({"model.lut-bins",
                       {{"bins", {bins[0], bins[1], bins[2], bins[3]}},
                        {"entries", lut.entries()},
                        {"condition", "led-sphere"}},
                       {{"nearest_delta_e00", percentiles(nearestDe)},
                        {"interpolated_delta_e00", percentiles(interpDe)}},
                       seconds,
                       {{"memory_mib", static_cast<double>(lut.payloadBytes()) / 1048576.0},
                        {"threads", hardwareThreads()},
                        {"target_seconds_default", 10.0},
                        {"runs", runs}}});
  }
  // The same default build with the exact multipole at every entry (no epidermis table).
  if (!opt.quick) {
    LutBuildOptions exact;
    exact.bins = {64, 10, 64, 4};
    exact.epidermisTableSamples = 0;
    LutBuildOptions tabulated = exact;
    tabulated.epidermisTableSamples = 2048;
    Lut a, b;
    // One build each (the exact one takes minutes): runs = 1.
    const double se = medianSeconds(
        1, [&] { a = buildLut(model, condition, exact); }, false);
    const double st = medianSeconds(
        1, [&] { b = buildLut(model, condition, tabulated); }, false);
    double maxDe = 0;
    for (std::size_t e = 0; e < a.entries(); ++e) {
      const auto x = a.featuresAt(e), y = b.featuresAt(e);
      maxDe = std::max(maxDe, deltaE2000(Vec3(x[0], x[1], x[2]), Vec3(y[0], y[1], y[2])));
    }
    results.push_back({"model.lut-build-method",
                       {{"method", "exact multipole"}, {"bins", {64, 10, 64, 4}}},
                       {{"delta_e00_max", 0.0}},
                       se,
                       {{"runs", 1}}});
    results.push_back({"model.lut-build-method",
                       {{"method", "tabulated epidermis"}, {"bins", {64, 10, 64, 4}}},
                       {{"delta_e00_max_vs_exact", maxDe}},
                       st,
                       {{"runs", 1}}});
  }
  return results;
}

// (c) Spectral step → colour error and time of the model's colour, against 1 nm.
std::vector<Result> spectralStep(const Options& opt) {
  const SkinModelConfig config;
  const auto params = randomParameters(config, opt.quick ? 100 : 400, 17);
  auto labs = [&](double step, double& seconds) {
    const WavelengthGrid grid{380, 780, step};
    const SkinModel model(config, grid);
    const Colorimeter c(loadObserver("2", grid), loadIlluminant("D65", grid));
    std::vector<Vec3> out;
    std::vector<double> r(grid.size());
    seconds = medianSeconds(timedRuns(opt),
                            [&] {
                              out.clear();
                              for (const auto& p : params) {
                                model.reflectance(p, r);
                                out.push_back(xyzToLab(c.xyz(r), c.white()));
                              }
                            }) /
              static_cast<double>(params.size());
    return out;
  };
  double s1 = 0;
  const auto reference = labs(1, s1);
  std::vector<Result> results;
  for (double step : {1.0, 2.0, 5.0, 10.0, 20.0}) {
    double seconds = 0;
    const auto got = step == 1.0 ? reference : labs(step, seconds);
    if (step == 1.0) seconds = s1;
    std::vector<double> de;
    for (std::size_t k = 0; k < got.size(); ++k) de.push_back(deltaE2000(got[k], reference[k]));
    results.push_back({"model.spectral-step",
                       {{"step_nm", step}, {"illuminant", "D65"}},
                       {{"delta_e00", percentiles(de)}, {"reference", "1 nm"}},
                       seconds,
                       {{"unit", "seconds per colour"}, {"runs", timedRuns(opt)}}});
  }
  return results;
}

// (d) Profile quadrature samples → error and time.
std::vector<Result> profileQuadrature(const Options& opt) {
  const SkinModel model;
  const SkinParameters p{0.0135, 0.5, 0.07, 0.25};
  std::vector<double> radii;
  for (double r = 0.01; r <= 8.0; r *= 1.25) radii.push_back(r);
  const std::size_t i650 = 54;
  const auto reference = model.profile(p, i650, radii, {32768, 0});
  std::vector<Result> results;
  for (int q : {256, 1024, 4096, 16384}) {
    if (opt.quick && q > 4096) break;
    std::vector<double> got;
    const double seconds = medianSeconds(opt, [&] { got = model.profile(p, i650, radii, {q, 0}); });
    double maxRel = 0;
    for (std::size_t k = 0; k < radii.size(); ++k)
      if (reference[k] > 1e-6 * reference.front())
        maxRel = std::max(maxRel, std::abs(got[k] - reference[k]) / reference[k]);
    results.push_back({"model.profile-quadrature",
                       {{"q_samples", q}, {"radii", radii.size()}, {"wavelength_nm", 650}},
                       {{"relative_error_max", maxRel}, {"reference", "32768 samples"}},
                       seconds,
                       {{"runs", timedRuns(opt)}}});
  }
  return results;
}

}  // namespace

std::vector<Case> modelCases() {
  return {
      {"model.poles",
       "multipole pole pairs (fixed, adaptive, closed form) -> error of R and T against 20000 "
       "pairs",
       poles},
      {"model.spectrum", "one reflectance spectrum (81 wavelengths): exact vs tabulated epidermis",
       spectrum},
      {"model.lut-bins",
       "LUT bins -> nearest and interpolated colour error against the model, build time, memory",
       lutBins},
      {"model.spectral-step", "spectral step -> colour error (D65 CIELAB) against 1 nm, and time",
       spectralStep},
      {"model.profile-quadrature",
       "Hankel quadrature samples -> profile error against 32768 samples, and time",
       profileQuadrature}};
}

}  // namespace skin::bench
