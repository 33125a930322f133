#pragma once
// Per-pixel parameter estimation by exact LUT search (paper §4.3), with optional bounded
// continuous refinement on the forward model.
#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "core/fit/denoise.h"
#include "core/fit/interp_refine.h"
#include "core/fit/lut_search.h"
#include "core/io/map_bundle.h"
#include "core/lut/lut.h"
#include "core/maps/pixels.h"
#include "core/nn/cascade.h"

namespace skin {

enum class FitMode {
  Joint,      // CIELAB under the broadband light + weighted isolated blue (the paper's protocol)
  Broadband,  // CIELAB only, 4D LUT (single-shot baseline)
  TwoD,       // CIELAB only, the 2D slice at fixed βm and Che
};
FitMode parseFitMode(std::string_view);  // "joint" | "broadband" | "2d"
std::string_view fitModeName(FitMode);

// LUT hit, LUT hit refined on the spectral model, the neural cascade (paper §6;
// FitOptions::network), or a start (the cascade's when a network is given, else the LUT hit)
// refined on the multilinearly interpolated LUT (core/fit/interp_refine.h).
enum class FitMethod { Lut, LutRefine, Nn, Interp };
FitMethod parseFitMethod(std::string_view);  // "lut" | "lut-refine" | "nn" | "interp"
std::string_view fitMethodName(FitMethod);
inline constexpr std::string_view kFitMethodNames = "lut|lut-refine|nn|interp";
// Whether a method reads FitOptions::network: nn needs it, interp starts from it when given.
inline bool methodNeedsNetwork(FitMethod m) {
  return m == FitMethod::Nn;
}
inline bool methodTakesNetwork(FitMethod m) {
  return m == FitMethod::Nn || m == FitMethod::Interp;
}

// The LUT shape each method is most accurate per second with: the search's default (fine in ∛Cm
// and ∛Ch, where a hit's quantisation shows), and interp's, finer in βm and Che, whose coarse
// bins otherwise dominate the interpolation error (bench fit.interp-model), at the same size.
inline constexpr std::array<int, 4> kInterpLutBins = {96, 24, 96, 12};
inline std::array<int, 4> defaultLutBins(FitMethod m) {
  return m == FitMethod::Interp ? kInterpLutBins : kDefaultLutBins;
}

struct PreparedLutSearch;

struct FitOptions {
  FitMode mode = FitMode::Joint;
  FitMethod method = FitMethod::Lut;
  SearchMethod search = SearchMethod::KdTree;
  PixelOptions pixels;
  double blueWeight = 100.0;  // scale of the blue albedo against CIELAB units in the joint search
  // Albedo under a named light (broadband and 2d modes): the image's colours are display sRGB
  // (linear or encoded per pixels.encoding), taken as CIELAB under this illuminant.
  std::optional<std::string> illuminant;
  double twoDBetam = 0.5, twoDChe = 0.25;  // the slice used by 2d (nearest bins)
  int refineIterations = 20;               // lut-refine's and interp's iteration bound
  // interp from the cascade: a pixel whose refined features stay further than this from its own
  // (in the search's weighted CIELAB units) is refined again from its LUT hit, the better kept.
  double fallbackDistance = 1.0;
  Interpolation interpolation = Interpolation::Cubic;  // interp's model of the LUT between entries
  SpatialOptions spatial;  // noise-weighted smoothing of the shots before any method (off)
  std::shared_ptr<const NnCascade> network;  // the nn method's trained cascade
  // The LUT search prepared for these options (prepareLutSearch); null: fitImages prepares its
  // own, building the kd-tree alongside the pixels.
  std::shared_ptr<const PreparedLutSearch> prepared;

  // The accepted range of the blue weight (check()). Below kMinBlueWeight a blue difference over
  // the whole albedo range weighs under 0.001 CIELAB units: the search is broadband's (use that
  // mode). Above kMaxBlueWeight a blue difference of 1e-4, under the LUT's spacing, outweighs the
  // whole CIELAB range: colour stops counting; by about 1e150 the squared distances overflow and
  // every pixel maps to the first LUT entry.
  static constexpr double kMinBlueWeight = 1e-3, kMaxBlueWeight = 1e6;
  static constexpr int kMaxRefineIterations = 10000;  // each costs 9 model evaluations per pixel
  // Throws skin::Error naming the option (as the CLI spells it) and its value when one makes no
  // sense (pixels.check() included). fitImages and prepareLutSearch check; the CLI and the GUI
  // rely on that.
  void check() const;
};

// The entries a fit searches (the whole LUT, or the 2d slice) and the nearest-entry search over
// their weighted features. Its kd-tree over the default LUT takes most of a second to build and
// depends only on the LUT, the mode, the blue weight, the search method and the 2d slice, so a
// caller fitting several images against one LUT (the bench, a session's views) prepares it once
// and passes it in FitOptions::prepared.
struct PreparedLutSearch {
  FitMode mode = FitMode::Joint;
  SearchMethod method = SearchMethod::KdTree;
  double blueWeight = 0;
  std::array<std::size_t, 2> sliceBins{};  // 2d: the βm and Che bins of the slice
  std::optional<Lut> slice;  // 2d: the searched slice; otherwise the LUT itself is searched
  std::optional<NearestSearch> search;  // empty for the nn method, which does not search
  bool treeFromCache = false;           // cachedLutSearch read the kd-tree instead of building it
};
// Throws as fitImages would for a LUT that does not suit the options.
std::shared_ptr<const PreparedLutSearch> prepareLutSearch(const Lut& lut, const FitOptions& options,
                                                          const JobContext& ctx = {});
// The same, with a kd-tree kept in the LUT cache folder (cacheDirectory, file
// search-CONDITION-DIGEST.kdtree, keyed by the LUT's hashes and bins and the options): read back
// when it is there and checked against the points (NearestSearch's saved-tree constructor), else
// built and saved. A file that does not match or does not load is reported through `log` and
// replaced; a cache that cannot be written is reported and the search used all the same. Brute
// force and the nn method keep nothing.
std::shared_ptr<const PreparedLutSearch> cachedLutSearch(
    const Lut& lut, const FitOptions& options, const JobContext& ctx = {},
    const std::function<void(const std::string&)>& log = {},
    const std::filesystem::path& cacheDirectory = lutCacheDirectory());

struct FitStats {
  MaskCounts counts;
  std::size_t negativeBlueClamped = 0;
  // Fitted pixels whose residual exceeds kOutsideGamutDeltaE: colours the model cannot make,
  // fitted to the nearest it can (their residual_dE says how far).
  std::size_t outsideGamut = 0;
  static constexpr double kOutsideGamutDeltaE = 2.0;
  // interp from the cascade: pixels refined again from the LUT search's hit.
  std::size_t searchFallbacks = 0;
  double residualMedian = 0, residualP95 = 0, residualMax = 0;  // ΔE00 over fitted pixels
  double seconds = 0;
};

struct FitResult {
  MapBundle maps;
  FitStats stats;
};

// The LUT condition a fit needs: led-sphere for the rig path, the illuminant for albedo fits.
std::string requiredLutCondition(const FitOptions& options);
// For the nn method: the network is there, suits the mode and the condition, and was trained for
// this model configuration and rig; throws naming the model file. Nothing for the other methods.
void requireNetworkFor(const FitOptions& options, const SkinModel& model, const RigProfile& rig);

// broadband and blueMix as read from disk (encoded per options.pixels.encoding); blueMix is
// required for joint mode. The LUT must match requiredLutCondition(options), and
// options.prepared, if set, must have been prepared from this LUT with these options (checked
// entry by entry).
FitResult fitImages(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                    const Image& broadband, const Image* blueMix, const Image* mask,
                    const FitOptions& options, const JobContext& ctx = {});

// The features of a decoded pixel set: per fitted pixel (L, a, b[, w·blue]).
struct PixelFeatures {
  int dims = 3;
  std::vector<double> values;       // fitted pixels × dims
  std::vector<std::size_t> pixels;  // index of each fitted pixel in the image
  std::vector<Vec3> lab;            // CIELAB of each fitted pixel
};

}  // namespace skin
