#include "core/fit/fit.h"

#include "core/util/sha256.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/color/cat.h"
#include "core/color/fast_lab.h"
#include "core/fit/denoise.h"
#include "core/fit/interp_refine.h"
#include "core/fit/isolation.h"
#include "core/fit/refine.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/memory.h"

namespace skin {

FitMode parseFitMode(std::string_view s) {
  if (s == "joint") return FitMode::Joint;
  if (s == "broadband") return FitMode::Broadband;
  if (s == "2d") return FitMode::TwoD;
  fail("fit mode '", s, "': expected joint, broadband or 2d");
}

std::string_view fitModeName(FitMode m) {
  return m == FitMode::Joint ? "joint" : m == FitMode::Broadband ? "broadband" : "2d";
}

FitMethod parseFitMethod(std::string_view s) {
  if (s == "lut") return FitMethod::Lut;
  if (s == "lut-refine") return FitMethod::LutRefine;
  if (s == "nn") return FitMethod::Nn;
  if (s == "interp") return FitMethod::Interp;
  fail("fit method '", s, "': expected lut, lut-refine, nn or interp");
}

std::string_view fitMethodName(FitMethod m) {
  switch (m) {
    case FitMethod::Lut:
      return "lut";
    case FitMethod::LutRefine:
      return "lut-refine";
    case FitMethod::Nn:
      return "nn";
    case FitMethod::Interp:
      return "interp";
  }
  return "lut";
}

void requireNetworkFor(const FitOptions& o, const SkinModel& model, const RigProfile& rig) {
  if (!methodTakesNetwork(o.method)) return;
  if (!o.network) {
    if (methodNeedsNetwork(o.method)) fail("the nn method needs a trained model (--model)");
    return;
  }
  if (o.mode == FitMode::TwoD)
    fail("the cascade estimates all four parameters: use mode joint or broadband with --model");
  const NnInput wanted = o.mode == FitMode::Joint ? NnInput::BroadbandBlue : NnInput::Broadband;
  if (o.network->input != wanted)
    fail(o.network->source, ": trained for ", nnInputName(o.network->input), " input; mode ",
         fitModeName(o.mode), " needs ", nnInputName(wanted));
  const std::string condition = requiredLutCondition(o);
  if (o.network->condition != condition)
    fail(o.network->source, ": trained on condition '", o.network->condition, "', this fit needs '",
         condition, "'");
  o.network->requireCompatible(model, rig, o.network->source);
}

std::string requiredLutCondition(const FitOptions& o) {
  if (o.illuminant) {
    if (o.mode == FitMode::Joint)
      fail("--illuminant fits an albedo: use mode broadband or 2d, not joint");
    return *o.illuminant;
  }
  return "led-sphere";
}

void FitOptions::check() const {
  pixels.check();
  spatial.check();
  if (!(blueWeight >= kMinBlueWeight && blueWeight <= kMaxBlueWeight))
    fail("fit option blue-weight = ", blueWeight, ": expected ", kMinBlueWeight, " to ",
         kMaxBlueWeight, " (beyond, one feature swamps the other and the squared distances ",
         "overflow)");
  if (refineIterations < 0 || refineIterations > kMaxRefineIterations)
    fail("fit option refine-iterations = ", refineIterations, ": expected 0 to ",
         kMaxRefineIterations);
  // The 2d slice is the nearest bins: any finite value has one.
  if (!std::isfinite(twoDBetam)) fail("fit option 2d betam = ", twoDBetam, ": expected a number");
  if (!std::isfinite(twoDChe)) fail("fit option 2d Che = ", twoDChe, ": expected a number");
  if (illuminant && illuminant->empty()) fail("fit option illuminant: empty name");
  if (!(fallbackDistance >= 0 && std::isfinite(fallbackDistance)))
    fail("fit option fallback-distance = ", fallbackDistance, ": expected a finite distance >= 0");
}

namespace {

int searchDims(FitMode mode) {
  return mode == FitMode::Joint ? 4 : 3;
}

// 2d searches the slice at the βm and Che bins nearest to the requested values.
std::array<std::size_t, 2> twoDSliceBins(const Lut& lut, const FitOptions& o) {
  const auto sizes = lut.axes.sizes();
  const std::size_t probe = lut.nearestEntry({0.01, o.twoDBetam, 0.01, o.twoDChe});
  return {(probe / (sizes[2] * sizes[3])) % sizes[1], probe % sizes[3]};
}

// What a search prepared for these options is, without its search structure.
std::shared_ptr<PreparedLutSearch> describeSearch(const Lut& lut, const FitOptions& o) {
  auto p = std::make_shared<PreparedLutSearch>();
  p->mode = o.mode;
  p->method = o.search;
  p->blueWeight = o.blueWeight;
  if (o.mode == FitMode::TwoD) {
    p->sliceBins = twoDSliceBins(lut, o);
    p->slice.emplace(lut.slice2d(p->sliceBins[0], p->sliceBins[1]));
  }
  return p;
}

// The searched entries' features as the search compares them: L, a, b and the blue weight
// times the blue albedo (joint), entry by entry.
double weightedFeature(const Lut& searched, const FitOptions& o, std::size_t entry, int k) {
  const float f = searched.featuresAt(entry)[static_cast<std::size_t>(k)];
  return k == 3 ? o.blueWeight * f : double{f};
}

std::vector<double> weightedFeatures(const Lut& searched, const FitOptions& o,
                                     const JobContext& ctx) {
  const int dims = searchDims(o.mode);
  const std::size_t stride = static_cast<std::size_t>(dims);
  std::vector<double> points = largeVector<double>(searched.entries() * stride);
  parallelFor(
      searched.entries(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i)
          for (int k = 0; k < dims; ++k)
            points[i * stride + static_cast<std::size_t>(k)] = weightedFeature(searched, o, i, k);
      },
      ctx);
  return points;
}

// A prepared search used for a fit must be the one prepareLutSearch(lut, o) would give.
void requirePreparedFor(const PreparedLutSearch& p, const Lut& lut, const FitOptions& o,
                        const JobContext& ctx) {
  if (p.mode != o.mode || p.method != o.search || p.blueWeight != o.blueWeight)
    fail("the prepared LUT search is for mode ", fitModeName(p.mode), ", search ",
         p.method == SearchMethod::KdTree ? "kdtree" : "brute", ", blue weight ", p.blueWeight,
         "; this fit asks for mode ", fitModeName(o.mode), ", search ",
         o.search == SearchMethod::KdTree ? "kdtree" : "brute", ", blue weight ", o.blueWeight);
  if (p.search.has_value() != (o.method != FitMethod::Nn))
    fail("the prepared LUT search was prepared for ", p.search ? "a LUT method" : "the nn method",
         ", this fit uses method ", fitMethodName(o.method));
  if (o.mode == FitMode::TwoD) {
    const auto bins = twoDSliceBins(lut, o);
    const Lut expected = lut.slice2d(bins[0], bins[1]);
    if (!p.slice || p.sliceBins != bins || p.slice->features != expected.features)
      fail("the prepared LUT search is for another 2d slice or another LUT");
  }
  if (!p.search) return;
  const Lut& searched = p.slice ? *p.slice : lut;
  const int dims = p.search->dims();
  const std::size_t stride = static_cast<std::size_t>(dims);
  if (dims != searchDims(o.mode) || p.search->size() != searched.entries())
    fail("the prepared LUT search has ", p.search->size(), " entries of ", dims,
         " features; this fit searches ", searched.entries(), " of ", searchDims(o.mode));
  std::atomic<bool> same{true};
  parallelFor(
      searched.entries(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e && same.load(std::memory_order_relaxed); ++i)
          for (int k = 0; k < dims; ++k)
            if (p.search->points()[i * stride + static_cast<std::size_t>(k)] !=
                weightedFeature(searched, o, i, k))
              same = false;
      },
      ctx);
  if (!same) fail("the prepared LUT search was prepared from another LUT");
}

// The LUT must be built for the condition the options need.
void requireLutFor(const Lut& lut, const FitOptions& o) {
  const std::string condition = requiredLutCondition(o);
  if (lut.condition != condition)
    fail("the LUT was built for condition '", lut.condition, "' but this fit needs '", condition,
         "'");
}

void requireValidOptions(const FitOptions& o) {
  o.check();
}

void requireBlueFeature(const Lut& searched, const FitOptions& o) {
  if (o.mode == FitMode::Joint && searched.featureCount() < 4)
    fail("joint mode needs a LUT with the blue feature");
}

// What fitImages checks of the LUT and the options before it searches.
void requirePreparable(const Lut& lut, const FitOptions& o) {
  requireLutFor(lut, o);
  requireValidOptions(o);
  requireBlueFeature(lut, o);
}

}  // namespace

std::shared_ptr<const PreparedLutSearch> prepareLutSearch(const Lut& lut, const FitOptions& o,
                                                          const JobContext& ctx) {
  requirePreparable(lut, o);
  std::shared_ptr<PreparedLutSearch> p = describeSearch(lut, o);
  const Lut& searched = p->slice ? *p->slice : lut;
  if (o.method != FitMethod::Nn)
    p->search.emplace(weightedFeatures(searched, o, ctx), searchDims(o.mode), o.search);
  return p;
}

std::shared_ptr<const PreparedLutSearch> cachedLutSearch(
    const Lut& lut, const FitOptions& o, const JobContext& ctx,
    const std::function<void(const std::string&)>& log, const std::filesystem::path& dir) {
  if (o.method == FitMethod::Nn || o.search != SearchMethod::KdTree)
    return prepareLutSearch(lut, o, ctx);
  requirePreparable(lut, o);
  std::shared_ptr<PreparedLutSearch> p = describeSearch(lut, o);
  const Lut& searched = p->slice ? *p->slice : lut;
  const int dims = searchDims(o.mode);
  const nlohmann::json header = {{"format", "skinstudio-lut-search"},
                                 {"version", 1},
                                 {"lut",
                                  {{"condition", lut.condition},
                                   {"hashes", lut.hashes},
                                   {"bins", lut.info()["bins"]},
                                   {"features", lut.featureNames}}},
                                 {"mode", fitModeName(o.mode)},
                                 {"blue_weight", o.blueWeight},
                                 {"slice_bins", p->sliceBins}};
  const std::filesystem::path file = dir / ("search-" + cacheSafeName(lut.condition) + "-" +
                                            sha256Hex(jsonText(header)).substr(0, 16) + ".kdtree");
  std::error_code ec;
  if (std::filesystem::exists(file, ec)) {
    try {
      const std::string bytes = readTextFile(file, kMaxBinaryFileBytes);
      const std::size_t newline = bytes.find('\n');
      if (newline == std::string::npos) fail("no header line");
      // parseJson throws on a header that is not JSON (nlohmann's non-throwing parse returns a
      // "discarded" value, which compares neither equal nor unequal to anything).
      if (parseJson(std::string_view(bytes).substr(0, newline), "header line") != header)
        fail("saved for another LUT or other options");
      p->search.emplace(weightedFeatures(searched, o, ctx), dims,
                        std::string_view(bytes).substr(newline + 1));
      p->treeFromCache = true;
      return p;
    } catch (const Error& e) {
      if (log) log(file.string() + ": " + e.what() + "; rebuilding the search tree");
    }
  }
  p->search.emplace(weightedFeatures(searched, o, ctx), dims, SearchMethod::KdTree);
  std::string bytes = jsonText(header) + "\n";
  p->search->appendTree(bytes);
  try {
    std::filesystem::create_directories(dir, ec);
    writeFileAtomic(file, bytes);
  } catch (const Error& e) {
    if (log) log(std::string(e.what()) + "; the search tree is not cached");
  }
  return p;
}

namespace {

// What fitImages checks before any pixel is read.
void requireFittable(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                     const Image* blueMix, const FitOptions& o) {
  requireLutFor(lut, o);
  if (lut.hashes.value("model_config", "") != model.config().hash())
    fail("the LUT was built for another model configuration (hash ",
         lut.hashes.value("model_config", ""), ")");
  if (o.mode == FitMode::Joint && !blueMix)
    fail("joint mode needs the broadband+blue shot (--blue-mix)");
  requireValidOptions(o);
  requireNetworkFor(o, model, rig);
}

// The decoded shots as the search sees them: which pixels are fitted and their query features.
struct PixelQueries {
  DecodedImage bb;
  std::size_t negativeBlueClamped = 0;
  std::vector<std::size_t> fittedPixels;
  std::vector<double> queries;       // per fitted pixel: CIELAB, then the weighted blue (joint)
  std::vector<std::uint32_t> order;  // the kd-tree's visiting order of the queries
};

// Isolation on the decoded linear values (Eq. 1), as isolateBlue does on linear images of them:
// the registration check on the green values, and the blue channel as the blue albedo, without
// linear copies of the two shots. Pixels unusable in the mixed shot only are masked.
std::vector<double> isolatedBlueAlbedo(PixelQueries& q, const DecodedImage& mix,
                                       const RigProfile& rig, const RigColorimetry& bc,
                                       const JobContext& quiet) {
  DecodedImage& bb = q.bb;
  if (mix.width != bb.width || mix.height != bb.height)
    fail("the broadband shot is ", bb.width, "x", bb.height, " but the broadband+blue shot is ",
         mix.width, "x", mix.height);
  requireBlueMixDelta(rig.blueMixDelta);
  requireRegistered(
      bb.width, bb.height, [&](std::size_t p) { return static_cast<float>(bb.rgb[p][1]); },
      [&](std::size_t p) { return static_cast<float>(mix.rgb[p][1]); });
  std::vector<double> blueAlbedo;
  resizeLarge(blueAlbedo, bb.rgb.size());
  std::atomic<std::size_t> clamped{0};
  parallelFor(
      bb.rgb.size(),
      [&](std::size_t b, std::size_t e) {
        std::size_t chunkClamped = 0;
        for (std::size_t p = b; p < e; ++p)
          for (int c = 0; c < 3; ++c) {
            float v = isolatedValue(static_cast<float>(bb.rgb[p][c]),
                                    static_cast<float>(mix.rgb[p][c]), rig.blueMixDelta);
            if (v < 0) {
              v = 0;
              ++chunkClamped;
            }
            if (c == 2) blueAlbedo[p] = v / bc.blueWhite;
          }
        clamped += chunkClamped;
      },
      quiet);
  q.negativeBlueClamped = clamped;
  for (std::size_t p = 0; p < bb.rgb.size(); ++p) {
    if (!mix.mask[p] && bb.mask[p]) {  // unusable in the mixed shot only
      bb.mask[p] = 0;
      --bb.counts.fitted;
      ++bb.counts.otherShot;
    }
  }
  return blueAlbedo;
}

// Decodes the shots, isolates the blue (joint), and computes each fitted pixel's CIELAB (and
// weighted blue albedo) as the search's query.
void decodeQueries(PixelQueries& q, const RigProfile& rig, const WavelengthGrid& grid,
                   const Image& broadband, const Image* blueMix, const Image* mask,
                   const FitOptions& o, bool kdTreeOrder, const JobContext& quiet) {
  const int dims = searchDims(o.mode);
  const std::size_t stride = static_cast<std::size_t>(dims);
  DecodedImage& bb = q.bb;
  bb = decodeImage(broadband, o.pixels, rig.gamma, mask, "broadband shot");
  requireWhiteLevelFits(bb, o.pixels, "broadband shot");
  std::vector<double> blueAlbedo;
  std::optional<RigColorimetry> bc;
  if (!o.illuminant) bc = rigColorimetry(rig, grid);
  std::optional<DecodedImage> mix;
  if (o.mode == FitMode::Joint)
    mix = decodeImage(*blueMix, o.pixels, rig.gamma, mask, "broadband+blue shot");
  smoothShots(bb, mix ? &*mix : nullptr, o.spatial, quiet);
  if (mix) blueAlbedo = isolatedBlueAlbedo(q, *mix, rig, *bc, quiet);

  if (bb.counts.fitted == 0)
    fail("no pixel can be fitted: ", bb.counts.black, " black, ", bb.counts.saturated,
         " saturated, ", bb.counts.nonFinite, " not finite, ", bb.counts.userMasked, " masked, ",
         bb.counts.otherShot, " unusable in the other shot");
  // Per-pixel CIELAB.
  Vec3 white;
  Mat3 toXyz;
  if (o.illuminant) {
    const Spectrum light = loadIlluminant(*o.illuminant, grid);
    white = Colorimeter(loadObserver("2", grid), light).white();
    toXyz = displaySrgbToXyzUnder(white, rig.cat);
  } else {
    white = bc->white;
    toXyz = bc->cameraToXyz;
  }
  reserveLarge(q.fittedPixels, bb.counts.fitted);
  for (std::size_t p = 0; p < bb.rgb.size(); ++p)
    if (bb.mask[p]) q.fittedPixels.push_back(p);
  resizeLarge(q.queries, q.fittedPixels.size() * stride);
  const FastLab toLab(white);
  parallelFor(
      q.fittedPixels.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) {
          const std::size_t p = q.fittedPixels[k];
          const Vec3 lab = toLab(toXyz * bb.rgb[p]);
          for (std::size_t c = 0; c < 3; ++c) q.queries[k * stride + c] = lab[static_cast<int>(c)];
          if (dims == 4) q.queries[k * stride + 3] = o.blueWeight * blueAlbedo[p];
        }
      },
      quiet);
  if (kdTreeOrder) q.order = NearestSearch::searchOrder(q.queries, dims);
}

// The fit's estimates: the LUT hits (and, for lut-refine, their refinement on the tabulated
// model), the cascade's (paper §6), or either refined on the interpolated LUT. `hits` stays empty
// for nn and interp; `params` for the plain LUT.
struct Estimates {
  std::vector<std::size_t> hits;
  std::vector<SkinParameters> params;
  std::optional<TabulatedSkinModel> fast;  // lut-refine: the model the residuals are taken on
  std::optional<LutCondition> cond;
  std::size_t searchFallbacks = 0;  // interp from the cascade: pixels refined from their LUT hit
};

// The cascade's estimates for the fitted pixels, from the unweighted features (paper §6).
std::vector<SkinParameters> cascadeEstimates(const PixelQueries& q, const FitOptions& o, int dims,
                                             const JobContext& work) {
  const std::size_t n = q.fittedPixels.size(), stride = static_cast<std::size_t>(dims);
  if (dims != 4) return o.network->predict(q.queries, n, work);  // the features as they are
  // Fresh memory on huge pages (a first touch of 4 KiB pages costs more than the copy).
  std::vector<double> in = largeVector<double>(q.queries.size());
  JobContext quiet;
  quiet.cancel = work.cancel;
  quiet.threads = work.threads;
  parallelFor(
      n,
      [&](std::size_t b, std::size_t e) {
        std::copy(q.queries.begin() + static_cast<std::ptrdiff_t>(b * stride),
                  q.queries.begin() + static_cast<std::ptrdiff_t>(e * stride),
                  in.begin() + static_cast<std::ptrdiff_t>(b * stride));
        for (std::size_t k = b; k < e; ++k) in[k * stride + 3] /= o.blueWeight;
      },
      quiet);
  return o.network->predict(in, n, work);
}

// interp: each start refined on the interpolated LUT; from the cascade, the pixels left further
// than fallbackDistance from their features are searched and refined again from the hit.
void refineInterpolated(Estimates& est, const PreparedLutSearch& prepared, const Lut& searched,
                        const PixelQueries& q, const FitOptions& o, int dims,
                        const JobContext& refineCtx, const JobContext& quiet) {
  const std::size_t stride = static_cast<std::size_t>(dims);
  const InterpolatedLut model(searched, dims, {1, 1, 1, o.blueWeight}, o.interpolation);
  const std::array<bool, 4> refined = {true, o.mode != FitMode::TwoD, true,
                                       o.mode != FitMode::TwoD};
  std::vector<double> cost = largeVector<double>(est.params.size());
  parallelFor(
      est.params.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) {
          const InterpRefinement r = refineOnInterpolated(
              model, &q.queries[k * stride], est.params[k], o.refineIterations, refined);
          est.params[k] = r.parameters;
          cost[k] = r.cost;
        }
      },
      refineCtx);
  if (!o.network) return;
  const double limit = o.fallbackDistance * o.fallbackDistance;
  std::vector<std::size_t> far;
  for (std::size_t k = 0; k < cost.size(); ++k)
    if (cost[k] > limit) far.push_back(k);
  est.searchFallbacks = far.size();
  if (far.empty()) return;
  std::vector<double> farQueries(far.size() * stride);
  for (std::size_t i = 0; i < far.size(); ++i)
    std::copy_n(&q.queries[far[i] * stride], stride, &farQueries[i * stride]);
  const std::vector<std::size_t> hits = prepared.search->nearestAll(farQueries, quiet);
  parallelFor(
      far.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
          const std::size_t k = far[i];
          const InterpRefinement r =
              refineOnInterpolated(model, &q.queries[k * stride], searched.parametersAt(hits[i]),
                                   o.refineIterations, refined);
          if (r.cost < cost[k]) est.params[k] = r.parameters;
        }
      },
      quiet);
}

Estimates estimate(const SkinModel& model, const RigProfile& rig, const PreparedLutSearch& prepared,
                   const Lut& searched, const PixelQueries& q, const FitOptions& o,
                   const JobContext& ctx, const JobContext& quiet) {
  const int dims = searchDims(o.mode);
  const std::size_t stride = static_cast<std::size_t>(dims);
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "fitting";
  Estimates est;
  if (o.method == FitMethod::Nn) {
    est.params = cascadeEstimates(q, o, dims, work);
    return est;
  }
  JobContext refineCtx = ctx;
  refineCtx.stage = "refining";
  if (o.method == FitMethod::Interp && o.network) {
    est.params = cascadeEstimates(q, o, dims, work);
    refineInterpolated(est, prepared, searched, q, o, dims, refineCtx, quiet);
    return est;
  }
  est.hits = prepared.search->nearestAll(q.queries, work, q.order.empty() ? nullptr : &q.order);
  if (o.method == FitMethod::Lut) return est;
  resizeLarge(est.params, est.hits.size());  // the starting points
  parallelFor(
      est.params.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) est.params[k] = searched.parametersAt(est.hits[k]);
      },
      quiet);
  if (o.method == FitMethod::Interp) {
    est.hits.clear();
    refineInterpolated(est, prepared, searched, q, o, dims, refineCtx, quiet);
    return est;
  }
  est.fast.emplace(model);
  est.cond.emplace(makeLutCondition(requiredLutCondition(o), rig, model.grid()));
  const double weights[4] = {1, 1, 1, o.blueWeight};
  parallelFor(
      q.fittedPixels.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) {
          SkinParameters p = refine(*est.fast, *est.cond, &q.queries[k * stride], weights, dims,
                                    est.params[k], o.refineIterations);
          if (o.mode == FitMode::TwoD) {  // the 2d model keeps βm and Che fixed
            p.betam = est.params[k].betam;
            p.che = est.params[k].che;
          }
          est.params[k] = p;
        }
      },
      refineCtx);
  return est;
}

// Writes each fitted pixel's estimate into the maps and returns its ΔE00 residual: against the
// refined model, the LUT interpolated at the estimate (nn), or the LUT hit.
std::vector<double> writeEstimates(MapBundle& maps, const Estimates& est, const Lut& searched,
                                   const PixelQueries& q, const WavelengthGrid& grid,
                                   std::size_t stride, const FitOptions& o,
                                   const JobContext& quiet) {
  std::vector<double> residual = largeVector<double>(q.fittedPixels.size());
  // Channel references once, not a map lookup per pixel and channel.
  auto &cmMap = maps.channel("Cm"), &betamMap = maps.channel("betam"), &chMap = maps.channel("Ch"),
       &cheMap = maps.channel("Che"), &totalMap = maps.channel("Che_total"),
       &maskMap = maps.channel("mask"), &residualMap = maps.channel("residual_dE");
  // interp's residual on the model it fitted; nn's on the multilinear LUT.
  const InterpolatedLut colours(
      searched, 3, {1, 1, 1, 1},
      o.method == FitMethod::Interp ? o.interpolation : Interpolation::Linear);
  parallelFor(
      q.fittedPixels.size(),
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(grid.size());
        std::vector<float> f(searched.featureCount());
        for (std::size_t k = b; k < e; ++k) {
          const SkinParameters p =
              est.params.empty() ? searched.parametersAt(est.hits[k]) : est.params[k];
          Vec3 modelLab;
          if (est.fast) {
            est.fast->reflectance(p, r);
            est.cond->evaluate(r, f);
            modelLab = Vec3(f[0], f[1], f[2]);
          } else if (est.hits.empty()) {  // nn, interp: the LUT interpolated at the estimate
            double fi[3];
            colours.evaluate(InterpolatedLut::coordinates(p), fi, nullptr);
            modelLab = Vec3(fi[0], fi[1], fi[2]);
          } else {
            const auto entry = searched.featuresAt(est.hits[k]);
            modelLab = Vec3(entry[0], entry[1], entry[2]);
          }
          const double* x = &q.queries[k * stride];
          residual[k] = deltaE2000(Vec3(x[0], x[1], x[2]), modelLab);
          const std::size_t px = q.fittedPixels[k];
          cmMap[px] = static_cast<float>(p.cm);
          betamMap[px] = static_cast<float>(p.betam);
          chMap[px] = static_cast<float>(p.ch);
          cheMap[px] = static_cast<float>(p.che);
          totalMap[px] = static_cast<float>(p.cheAbsolute());
          maskMap[px] = 1.0f;
          residualMap[px] = static_cast<float>(residual[k]);
        }
      },
      quiet);
  return residual;
}

// Median, 95th percentile and maximum by selection, not a full sort of millions of values. A
// selection leaves only values at least as large behind its rank: the 95th percentile is
// selected among those behind the median, and the maximum is behind the 95th percentile.
void residualStatistics(std::vector<double>& residual, FitStats& stats) {
  if (residual.empty()) return;
  const auto at = [&](std::size_t rank) {
    return residual.begin() + static_cast<std::ptrdiff_t>(rank);
  };
  const std::size_t median = residual.size() / 2;
  const auto p95 = static_cast<std::size_t>(0.95 * static_cast<double>(residual.size() - 1));
  std::nth_element(residual.begin(), at(median), residual.end());
  stats.residualMedian = residual[median];
  std::nth_element(p95 > median ? at(median + 1) : residual.begin(), at(p95), residual.end());
  stats.residualP95 = residual[p95];
  stats.residualMax = *std::max_element(at(p95), residual.end());
}

// What a bundle records of the fit that made it.
void recordFit(nlohmann::json& m, const SkinModel& model, const RigProfile& rig, const Lut& lut,
               const FitOptions& o) {
  m["method"] = std::string(fitMethodName(o.method));
  m["mode"] = std::string(fitModeName(o.mode));
  if (o.method != FitMethod::Nn)
    m["search"] = o.search == SearchMethod::KdTree ? "kdtree" : "brute";
  m["input_encoding"] = std::string(inputEncodingName(o.pixels.encoding));
  m["white_level"] = o.pixels.whiteLevel;
  m["blue_weight"] = o.blueWeight;
  m["model_config_sha256"] = model.config().hash();
  m["model_config"] = model.config().toJson();
  m["rig_sha256"] = rig.hash();
  m["lut"] = {{"condition", lut.condition}, {"hashes", lut.hashes}, {"bins", lut.info()["bins"]}};
  if (o.illuminant) m["illuminant"] = *o.illuminant;
  if (o.method == FitMethod::LutRefine || o.method == FitMethod::Interp)
    m["refine_iterations"] = o.refineIterations;
  if (o.method == FitMethod::Interp) {
    m["start"] = o.network ? "nn" : "lut";
    m["interpolation"] = std::string(interpolationName(o.interpolation));
    if (o.network) m["fallback_distance"] = o.fallbackDistance;
  }
  if (o.spatial.enabled)
    m["spatial"] = {{"filter", "noise-weighted"},
                    {"radius", o.spatial.radius},
                    {"range_sigmas", o.spatial.rangeSigmas},
                    {"noise", {{"a", o.spatial.noise.a}, {"b", o.spatial.noise.b}}}};
  if (o.network && methodTakesNetwork(o.method))
    m["network"] = {{"input", nnInputName(o.network->input)},
                    {"condition", o.network->condition},
                    {"sha256", sha256Hex(o.network->toJson().dump())},
                    {"hashes", o.network->hashes}};
}

}  // namespace

FitResult fitImages(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                    const Image& broadband, const Image* blueMix, const Image* mask,
                    const FitOptions& o, const JobContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  requireFittable(model, rig, lut, blueMix, o);
  const int dims = searchDims(o.mode);
  JobContext quiet;  // the short per-pixel passes: cancellable, without progress of their own
  quiet.cancel = ctx.cancel;
  quiet.threads = ctx.threads;

  // The search a caller prepared, checked against this LUT and these options; or one of our own,
  // whose structure over the weighted LUT features is built while the shots are decoded and the
  // pixels' features computed: the kd-tree builds on one core and the decoding is mostly
  // serial, so the two fill both cores.
  std::shared_ptr<PreparedLutSearch> own;
  if (o.prepared)
    requirePreparedFor(*o.prepared, lut, o, quiet);
  else
    own = describeSearch(lut, o);
  const PreparedLutSearch& prepared = o.prepared ? *o.prepared : *own;
  const Lut& searched = prepared.slice ? *prepared.slice : lut;
  const bool lutSearch = o.method != FitMethod::Nn && !(dims == 4 && searched.featureCount() < 4);
  // interp from the cascade searches only its fallback pixels: no visiting order of all of them.
  const bool startsFromCascade = o.method == FitMethod::Interp && o.network;
  PixelQueries q;
  auto preparePixels = [&] {
    decodeQueries(q, rig, model.grid(), broadband, blueMix, mask, o,
                  lutSearch && o.search == SearchMethod::KdTree && !startsFromCascade, quiet);
  };
  auto prepareSearch = [&] {
    if (own && lutSearch) own->search.emplace(weightedFeatures(searched, o, quiet), dims, o.search);
  };
  // Side by side; one after the other (the pixels first, whose errors come first) on one thread.
  if (own)
    parallelFor(
        2,
        [&](std::size_t b, std::size_t e) {
          for (std::size_t t = b; t < e; ++t) {
            if (t == 0)
              preparePixels();
            else
              prepareSearch();
          }
        },
        quiet, 1);
  else
    preparePixels();

  requireBlueFeature(searched, o);
  const Estimates est = estimate(model, rig, prepared, searched, q, o, ctx, quiet);
  MapBundle maps = MapBundle::create(q.bb.width, q.bb.height);
  std::vector<double> residual = writeEstimates(maps, est, searched, q, model.grid(),
                                                static_cast<std::size_t>(dims), o, quiet);
  FitStats stats;
  stats.negativeBlueClamped = q.negativeBlueClamped;
  stats.counts = q.bb.counts;
  stats.searchFallbacks = est.searchFallbacks;
  stats.outsideGamut =
      static_cast<std::size_t>(std::count_if(residual.begin(), residual.end(), [](double r) {
        return r > FitStats::kOutsideGamutDeltaE;
      }));
  residualStatistics(residual, stats);
  recordFit(maps.metadata, model, rig, lut, o);
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return {std::move(maps), stats};
}

}  // namespace skin
