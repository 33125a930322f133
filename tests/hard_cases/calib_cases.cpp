// Hard cases: calibration. What a calibration cannot identify (an LED listed twice, a chart of
// identical greys, a series that does not respond to the light) is refused or flagged, never
// written as a result; weights and values at the edge of their range. Patch-level data only, so
// each case takes milliseconds.
#include <string>
#include <vector>

#include "core/calib/calibration.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "core/calib/response.h"
#include "core/color/colorimetry.h"
#include "core/util/error.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

namespace {

MetamerOptions metamer(std::vector<std::string> leds = {kLedNames.begin(), kLedNames.end()}) {
  MetamerOptions o;
  o.leds = std::move(leds);
  o.starts = 2;
  return o;
}

// The chart under D65 through a colorimetric (Luther) camera, as the 24 patch values.
std::vector<Vec3> d65Chart() {
  const WavelengthGrid g = IlluminantOptions{}.grid;
  return renderChartPatches(loadIlluminant("D65", g), colourMatching(g));
}

std::vector<ResponseShot> responseShots() {
  return renderResponseShots(RigProfile{}, {0.5, 0.5, 0.5}, {{"W57", 1.0}, {"Red", 0.6}}, 0, 5);
}

std::string warningsOf(const nlohmann::json& j) {
  std::string out;
  for (const auto& w : j["warnings"]) out += (out.empty() ? "" : "; ") + w.get<std::string>();
  return out.empty() ? "no warnings" : "warning: " + out;
}

std::vector<Case> metamerCases() {
  return {
      {"calibrate metamer --leds", "W57,W57", "error naming the LED listed twice",
       [] {
         return errorContaining(
             [] {
               fitMetamer(RigProfile{}, metamer({"W57", "W57"}));
             },
             {"'W57' is listed twice"});
       }},
      {"calibrate metamer --leds", "W57 alone", "weight 1",
       [] { return within(fitMetamer(RigProfile{}, metamer({"W57"})).weights.at("W57"), 1, 1); }},
      {"calibrate metamer --weights", "1e6,1 (the largest accepted)", "a finite fit, mean ΔE00 < 3",
       [] {
         MetamerOptions o = metamer();
         o.cameraWeight = MetamerOptions::kMaxWeight;
         return within(fitMetamer(RigProfile{}, o).meanDeltaE00, 0, 3, 3);
       }},
      {"calibrate metamer --weights", "1.01e6,1", "error naming w_c",
       [] {
         MetamerOptions o = metamer();
         o.cameraWeight = 1.01e6;
         return errorContaining([&] { fitMetamer(RigProfile{}, o); }, {"w_c = 1010000"});
       }},
      {"calibrate metamer --weights", "1e300,1", "error naming w_c (not \"XYZ component is NaN\")",
       [] {
         MetamerOptions o = metamer();
         o.cameraWeight = 1e300;
         return errorContaining([&] { fitMetamer(RigProfile{}, o); }, {"w_c = 1e+300"});
       }},
      {"calibrate metamer", "two LEDs with proportional spectra (W40 = W57)",
       "a result with a warning naming both",
       [] {
         RigProfile twins;
         twins.leds["W40"] = twins.leds["W57"];
         Outcome o = succeeds([&] { return warningsOf(fitMetamer(twins, metamer()).toJson()); });
         o.holds = o.holds && o.observed.find("W40 and W57") != std::string::npos;
         return o;
       }},
  };
}

std::vector<Case> illuminantCases() {
  return {
      {"calibrate illuminant (Luther)", "24 identical grey patches",
       "error with the condition number (M undetermined)",
       [] {
         return errorContaining(
             [] { recoverIlluminant(std::vector<Vec3>(24, Vec3(0.5, 0.5, 0.5)), {}); },
             {"condition number", "rank below 3"});
       }},
      {"calibrate illuminant (Luther)", "a ColorChecker under D65",
       "patch condition number well under 100",
       [] {
         const auto sv = recoverIlluminant(d65Chart(), {}).patchSingularValues;
         return within(sv[0] / sv[2], 1, 100 / 3.0, 3);
       }},
      {"calibrate illuminant", "patch 24 red at -0.015 (the white at 0.8)",
       "taken as 0, counted and warned of",
       [] {
         auto chart = d65Chart();
         chart[23][0] = -0.015;
         Outcome o = succeeds([&] { return warningsOf(recoverIlluminant(chart, {}).toJson()); });
         o.holds = o.holds && o.observed.find("1 patch value below") != std::string::npos;
         return o;
       }},
      {"calibrate illuminant", "patch 24 red at -0.017 (more than 2 % of the white below 0)",
       "error naming the patch and value",
       [] {
         auto chart = d65Chart();
         chart[23][0] = -0.017;
         return errorContaining([&] { recoverIlluminant(chart, {}); }, {"patch 24 R = -0.017"});
       }},
  };
}

std::vector<Case> responseCases() {
  return {
      {"calibrate response", "a series rendered at γ 0.5", "γ 0.5 recovered",
       [] { return within(fitResponse(responseShots(), RigProfile{}).gamma[1], 0.4999, 0.5001); }},
      {"calibrate response", "a uniform series (every value 0.5)",
       "error: γ at its lower bound (not \"converged\")",
       [] {
         auto shots = responseShots();
         for (auto& s : shots)
           for (auto& v : s.rgb) v = Vec3(0.5, 0.5, 0.5);
         return errorContaining([&] { fitResponse(shots, RigProfile{}); },
                                {"channel R", "lower bound 0.05"});
       }},
  };
}

}  // namespace

std::vector<Case> calibCases() {
  std::vector<Case> out = metamerCases();
  for (auto part : {illuminantCases(), responseCases()})
    out.insert(out.end(), part.begin(), part.end());
  return out;
}

}  // namespace skin::hard
