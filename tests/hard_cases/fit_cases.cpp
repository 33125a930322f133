// Hard cases: fit options. Each option at the largest (or smallest) value that still gives a fit
// of every pixel, and at the first value refused, on a 4 × 4 shot against a LUT of 8·3·8·2
// entries (a few milliseconds each).
#include <algorithm>
#include <limits>
#include <string>

#include "core/fit/fit.h"
#include "core/sim/capture.h"
#include "core/util/error.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

namespace {

constexpr double kWhite = 0.7;  // the shot's white level

struct Setup {
  SkinModel model;
  RigProfile rig;
  Lut lut;
  CapturePair pair;
};

// Uniform maps at a mid-range skin: every pixel is fittable.
const Setup& setup() {
  static const Setup s = [] {
    Setup t;
    LutBuildOptions o;
    o.bins = {8, 3, 8, 2};
    t.lut = buildLut(t.model, makeLutCondition("led-sphere", t.rig, WavelengthGrid{}), o);
    MapBundle maps = MapBundle::create(4, 4);
    const SkinParameters p{0.05, 0.5, 0.02, 0.25};
    for (std::size_t i = 0; i < maps.pixelCount(); ++i) {
      maps.channel("Cm")[i] = static_cast<float>(p.cm);
      maps.channel("betam")[i] = static_cast<float>(p.betam);
      maps.channel("Ch")[i] = static_cast<float>(p.ch);
      maps.channel("Che")[i] = static_cast<float>(p.che);
      maps.channel("Che_total")[i] = static_cast<float>(p.cheAbsolute());
      maps.channel("mask")[i] = 1;
    }
    t.pair = renderCapturePair(t.model, t.rig, maps, kWhite);
    return t;
  }();
  return s;
}

// The shot's median green: at half of it as the white level, most pixels decode above white.
double medianGreen() {
  const Image& b = setup().pair.broadband;
  std::vector<float> green;
  for (std::size_t p = 0; p < b.pixelCount(); ++p) green.push_back(b.at(p, 1));
  std::nth_element(green.begin(), green.begin() + static_cast<std::ptrdiff_t>(green.size() / 2),
                   green.end());
  return green[green.size() / 2];
}

FitOptions baseOptions() {
  FitOptions o;
  o.pixels.whiteLevel = kWhite;
  o.search = SearchMethod::Brute;  // no kd-tree to build for 16 pixels
  return o;
}

FitResult fit(const FitOptions& o) {
  const Setup& s = setup();
  return fitImages(s.model, s.rig, s.lut, s.pair.broadband, &s.pair.blueMix, nullptr, o);
}

// Holds when every pixel is fitted at a finite residual; observed: the count and the residual.
Outcome fitsEveryPixel(const FitOptions& o) {
  Outcome out = succeeds([&] {
    const FitResult r = fit(o);
    return concat(r.stats.counts.fitted, " of 16 pixels fitted, residual ΔE00 max ",
                  formatNumber(r.stats.residualMax, 3));
  });
  out.holds = out.holds && out.observed.rfind("16 of 16", 0) == 0 &&
              out.observed.find("nan") == std::string::npos &&
              out.observed.find("inf") == std::string::npos;
  return out;
}

Case refused(const std::string& subject, const std::string& extreme, const std::string& needle,
             FitOptions o) {
  return {subject, extreme, "error naming " + needle,
          [o, needle] { return errorContaining([&] { fit(o); }, {needle}); }};
}

Case fits(const std::string& subject, const std::string& extreme, FitOptions o) {
  return {subject, extreme, "every pixel fitted, finite residual",
          [o] { return fitsEveryPixel(o); }};
}

FitOptions with(void (*change)(FitOptions&)) {
  FitOptions o = baseOptions();
  change(o);
  return o;
}

}  // namespace

std::vector<Case> fitCases() {
  return {
      fits("fit --blue-weight", "1e6 (the largest accepted)",
           with([](FitOptions& o) { o.blueWeight = FitOptions::kMaxBlueWeight; })),
      refused("fit --blue-weight", "1.01e6", "blue-weight = 1010000",
              with([](FitOptions& o) { o.blueWeight = 1.01e6; })),
      refused("fit --blue-weight", "1e160 (squared distances overflow)", "blue-weight = 1e+160",
              with([](FitOptions& o) { o.blueWeight = 1e160; })),
      fits("fit --blue-weight", "0.001 (the smallest accepted)",
           with([](FitOptions& o) { o.blueWeight = FitOptions::kMinBlueWeight; })),
      refused("fit --blue-weight", "0.00099", "blue-weight = 0.00099",
              with([](FitOptions& o) { o.blueWeight = 0.00099; })),
      refused("fit --blue-weight", "NaN", "blue-weight = nan",
              with([](FitOptions& o) { o.blueWeight = std::numeric_limits<double>::quiet_NaN(); })),
      fits("fit --white-level", "twice the shot's (a dim exposure)",
           with([](FitOptions& o) { o.pixels.whiteLevel = 2 * kWhite; })),
      {"fit --white-level", "half the median pixel's green (skin brighter than white)",
       "error: most pixels brighter than a perfect white",
       [] {
         FitOptions o = baseOptions();
         o.pixels.whiteLevel = medianGreen() / 2;
         return errorContaining([&] { fit(o); }, {"brighter than a perfect white"});
       }},
      refused("fit --white-level", "1e-300", "white-level = 1e-300",
              with([](FitOptions& o) { o.pixels.whiteLevel = 1e-300; })),
      refused("fit --white-level", "0", "white-level = 0",
              with([](FitOptions& o) { o.pixels.whiteLevel = 0; })),
      refused("fit --white-level", "infinity", "white-level = inf", with([](FitOptions& o) {
                o.pixels.whiteLevel = std::numeric_limits<double>::infinity();
              })),
      fits("fit --saturation", "1e3 (nothing saturates)",
           with([](FitOptions& o) { o.pixels.saturation = 1e3; })),
      refused("fit --saturation", "-1", "saturation = -1",
              with([](FitOptions& o) { o.pixels.saturation = -1; })),
      refused("fit --saturation", "NaN (would mark nothing saturated)", "saturation = nan",
              with([](FitOptions& o) {
                o.pixels.saturation = std::numeric_limits<double>::quiet_NaN();
              })),
      refused("fit --saturation", "5e-5, below the black level", "at or below the black level",
              with([](FitOptions& o) { o.pixels.saturation = 5e-5; })),
      {"fit refinement iterations", "10000 (the largest accepted)", "accepted",
       [] {
         return succeeds([] {
           with([](FitOptions& o) {
             o.refineIterations = FitOptions::kMaxRefineIterations;
           }).check();
           return std::string("accepted");
         });
       }},
      refused("fit refinement iterations", "10001", "refine-iterations = 10001",
              with([](FitOptions& o) { o.refineIterations = 10001; })),
  };
}

}  // namespace skin::hard
