// Bench: what fitting accuracy costs in time (issue "fitting pipeline" §11).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "core/bench/bench.h"
#include "core/fit/accuracy.h"
#include "core/fit/fit.h"
#include "core/maps/maps_ops.h"
#include "core/sim/capture.h"
#include "core/util/error.h"

namespace skin::bench {

namespace {

// What every run of fit.methods shares: the model, the rig, the LED sphere's LUT and one
// rendered capture pair of the synthetic subject.
struct MethodsBench {
  int w = 0;
  SkinModel model;
  RigProfile rig;
  Lut lut;
  MapBundle truth;
  CapturePair pair;
  Spectrum w27;
  nlohmann::json image;
  FitOptions options;
};

// The tree as a second `skinstudio fit` gets it: built and saved into the LUT cache (a folder
// of the bench's own, new for each run), then read back and checked. Fills the median save and
// load times.
std::shared_ptr<const PreparedLutSearch> treeThroughCache(const Lut& lut, const FitOptions& m,
                                                          const Options& opt, double& save,
                                                          double& load) {
  std::shared_ptr<const PreparedLutSearch> loaded;
  std::vector<double> saves, loads;
  for (int run = 0; run < timedRuns(opt); ++run) {
    std::string folder =
        (std::filesystem::temp_directory_path() / "skinstudio-bench-XXXXXX").string();
    if (!mkdtemp(folder.data())) fail("bench: cannot create a temporary folder (", folder, ")");
    try {
      saves.push_back(wallSeconds([&] { cachedLutSearch(lut, m, {}, {}, folder); }));
      loads.push_back(wallSeconds([&] { loaded = cachedLutSearch(lut, m, {}, {}, folder); }));
    } catch (...) {
      std::filesystem::remove_all(folder);
      throw;
    }
    std::filesystem::remove_all(folder);
    if (!loaded->treeFromCache) fail("bench: the cached search tree was not read back");
  }
  save = median(saves);
  load = median(loads);
  return loaded;
}

// The kd-tree search in one mode on the whole image.
Result kdTreeRun(const MethodsBench& b, FitMode mode, const Options& opt) {
  FitOptions m = b.options;
  m.mode = mode;
  if (opt.log) opt.log(std::string("fit.methods: kd-tree ") + std::string(fitModeName(mode)));
  // Fits that build their own kd-tree (what a one-off `skinstudio fit` sees), then the tree
  // prepared and fits with it (a session fitting its views, the bench's seconds). Each a median;
  // no warm-up (the first own-tree fit is the process's first, which a one-off fit also is).
  const double ownTree = medianSeconds(
      opt, [&] { fitImages(b.model, b.rig, b.lut, b.pair.broadband, &b.pair.blueMix, nullptr, m); },
      false);
  const double prepare = medianSeconds(
      opt, [&] { m.prepared = prepareLutSearch(b.lut, m); }, false);
  // The fits below use the tree read back from the cache.
  double save = 0, load = 0;
  m.prepared = treeThroughCache(b.lut, m, opt, save, load);
  FitResult r;
  std::vector<double> times;
  const double t = medianSeconds(
      opt,
      [&] { r = fitImages(b.model, b.rig, b.lut, b.pair.broadband, &b.pair.blueMix, nullptr, m); },
      false, &times);
  const nlohmann::json runs = times;
  nlohmann::json acc = parameterErrors(r.maps, b.truth);
  acc["reconstruction_w27_delta_e00"] = reconstructionError(b.model, r.maps, b.truth, b.w27);
  acc["residual_delta_e00_median"] = r.stats.residualMedian;
  return {
      "fit.methods",
      {{"method", "lut"},
       {"search", "kdtree"},
       {"mode", fitModeName(mode)},
       {"image", b.image},
       {"lut_bins", {256, 10, 256, 4}},
       {"tree", "prepared"}},
      acc,
      t,
      {{"target_seconds", mode == FitMode::Joint ? nlohmann::json(2.0) : nlohmann::json(nullptr)},
       {"prepared_runs_seconds", runs},
       {"prepare_seconds", prepare},
       {"cached_tree_save_seconds", save},
       {"cached_tree_load_seconds", load},
       {"own_tree_seconds", ownTree}}};
}

// Every (w / sub)-th pixel of the pair and the truth, as a sub × sub image.
struct Subsample {
  MapBundle truth;
  Image broadband, blueMix;
};
Subsample subsampleOf(const MethodsBench& b, int sub) {
  const int w = b.w, stride = w / sub;
  Subsample out{MapBundle::create(sub, sub), b.pair.broadband, b.pair.blueMix};
  for (Image* img : {&out.broadband, &out.blueMix}) {
    img->width = img->height = sub;
    img->pixels.assign(static_cast<std::size_t>(sub * sub * 3), 0.0f);
  }
  for (int y = 0; y < sub; ++y)
    for (int x = 0; x < sub; ++x) {
      const std::size_t src = static_cast<std::size_t>(y * stride) * static_cast<std::size_t>(w) +
                              static_cast<std::size_t>(x * stride);
      const std::size_t dst = static_cast<std::size_t>(y * sub + x);
      for (const auto& [name, v] : b.truth.channels) out.truth.channel(name)[dst] = v[src];
      for (int c = 0; c < 3; ++c) {
        out.broadband.pixels[dst * 3 + static_cast<std::size_t>(c)] =
            b.pair.broadband.pixels[src * 3 + static_cast<std::size_t>(c)];
        out.blueMix.pixels[dst * 3 + static_cast<std::size_t>(c)] =
            b.pair.blueMix.pixels[src * 3 + static_cast<std::size_t>(c)];
      }
    }
  return out;
}

// A slow method on two subsamples, its time extrapolated to the whole image from the per-pixel
// slope (fixed costs such as building the search structure are kept once); brute force is
// compared pixel by pixel with the kd-tree fit `kd` of the larger subsample.
Result extrapolatedRun(const MethodsBench& b, FitMethod method, SearchMethod search,
                       const Subsample& big, const Subsample& small, const FitResult& kd,
                       const Options& opt) {
  FitOptions m = b.options;
  m.method = method;
  m.search = search;
  if (opt.log)
    opt.log(std::string("fit.methods: ") + std::string(fitMethodName(method)) + " on subsamples");
  const int bigSide = big.broadband.width;
  const double pixels = static_cast<double>(b.w) * b.w, nBig = bigSide * bigSide,
               nSmall = small.broadband.width * small.broadband.width;
  FitResult r;
  // Medians (the slope of two single runs can come out negative on a busy machine).
  const double tBig = medianSeconds(
      opt, [&] { r = fitImages(b.model, b.rig, b.lut, big.broadband, &big.blueMix, nullptr, m); },
      false);
  const double tSmall = medianSeconds(
      opt, [&] { fitImages(b.model, b.rig, b.lut, small.broadband, &small.blueMix, nullptr, m); },
      false);
  const double perPixel = std::max(0.0, (tBig - tSmall) / (nBig - nSmall));
  const double fixed = std::max(0.0, tBig - perPixel * nBig);
  nlohmann::json acc = parameterErrors(r.maps, big.truth);
  acc["residual_delta_e00_median"] = r.stats.residualMedian;
  if (search == SearchMethod::Brute) {
    std::size_t same = 0;
    for (std::size_t p = 0; p < big.truth.pixelCount(); ++p)
      same += r.maps.channel("Cm")[p] == kd.maps.channel("Cm")[p] &&
              r.maps.channel("Ch")[p] == kd.maps.channel("Ch")[p] &&
              r.maps.channel("betam")[p] == kd.maps.channel("betam")[p] &&
              r.maps.channel("Che")[p] == kd.maps.channel("Che")[p];
    acc["identical_to_kdtree"] = static_cast<double>(same) / nBig;
  }
  return {"fit.methods",
          {{"method", fitMethodName(method)},
           {"search", search == SearchMethod::Brute ? "brute" : "kdtree"},
           {"mode", "joint"},
           {"image", b.image},
           {"measured_pixels", bigSide * bigSide}},
          acc,
          fixed + perPixel * pixels,
          {{"extrapolated", true}, {"seconds_per_pixel", perPixel}, {"fixed_seconds", fixed}}};
}

// Method × mode on one large image: kd-tree joint and broadband in full, brute force and
// refinement on a subsample with the time extrapolated to the whole image.
std::vector<Result> methods(const Options& opt) {
  MethodsBench b;
  b.w = opt.quick ? 512 : 2048;
  const int w = b.w;
  b.lut = buildLut(b.model, makeLutCondition("led-sphere", b.rig, b.model.grid()), {});
  if (opt.log)
    opt.log("fit.methods: rendering a " + std::to_string(w) + "x" + std::to_string(w) +
            " capture pair");
  b.truth = syntheticFitSubject(w);
  b.pair = renderCapturePair(b.model, b.rig, b.truth, 0.7);
  b.w27 = b.rig.ledSpectrum("W27", b.model.grid());
  b.image = {w, w};
  b.options.pixels.whiteLevel = 0.7;
  std::vector<Result> out;
  for (FitMode mode : {FitMode::Joint, FitMode::Broadband}) out.push_back(kdTreeRun(b, mode, opt));
  const int big = opt.quick ? 32 : 48, small = big / 2;
  const Subsample bigSample = subsampleOf(b, big), smallSample = subsampleOf(b, small);
  const FitResult kd =
      fitImages(b.model, b.rig, b.lut, bigSample.broadband, &bigSample.blueMix, nullptr, b.options);
  for (const auto& [method, search] : {std::pair{FitMethod::Lut, SearchMethod::Brute},
                                       std::pair{FitMethod::LutRefine, SearchMethod::KdTree}})
    out.push_back(extrapolatedRun(b, method, search, bigSample, smallSample, kd, opt));
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
  return out;
}

// LUT size → parameter error and time on one image.
std::vector<Result> lutSizes(const Options& opt) {
  const int w = opt.quick ? 128 : 512;
  const SkinModel model;
  const RigProfile rig;
  const MapBundle truth = syntheticFitSubject(w);
  const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
  std::vector<Result> out;
  for (std::array<int, 4> bins :
       std::vector<std::array<int, 4>>{{64, 10, 64, 4}, {128, 10, 128, 4}, {256, 10, 256, 4}}) {
    LutBuildOptions lo;
    lo.bins = bins;
    Lut lut;
    const double build = medianSeconds(
        opt, [&] { lut = buildLut(model, makeLutCondition("led-sphere", rig, model.grid()), lo); },
        false);
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    FitResult r;
    const double t = medianSeconds(
        opt, [&] { r = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, o); });
    nlohmann::json acc = parameterErrors(r.maps, truth);
    acc["residual_delta_e00_median"] = r.stats.residualMedian;
    out.push_back({"fit.lut-size",
                   {{"lut_bins", bins}, {"image", {w, w}}, {"mode", "joint"}},
                   acc,
                   t,
                   {{"lut_build_seconds", build}}});
  }
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: medianSeconds(opt, ...)
  return out;
}

}  // namespace

std::vector<Case> fitCases() {
  return {{"fit.methods",
           "kd-tree joint/broadband on a 2048^2 capture pair; brute force and refinement "
           "extrapolated from a subsample",
           methods},
          {"fit.lut-size", "LUT bins -> parameter error and fit time on a 512^2 capture pair",
           lutSizes}};
}

}  // namespace skin::bench
