// Hard cases: model. Every range the model configuration and the diffusion code validate, tried
// at both ends (the last accepted value gives a sane result, the first rejected one a named
// error), the σa → 0 and σa → ∞ ends of the multipole, and the CLI options that read counts.
#include <QString>
#include <QStringList>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "core/skin/diffusion.h"
#include "core/skin/model_config.h"
#include "core/skin/skin_model.h"
#include "core/util/error.h"
#include "tests/fresnel_reference.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {
namespace {

using skin::test::exactDiffuseFresnel;

// Holds when the fit's A at η is within 2 % of A from the exact mean.
Outcome fitHolds(double eta) {
  const double a = boundaryA(eta), exact = exactDiffuseFresnel(eta);
  const double aExact = (1.0 + exact) / (1.0 - exact);
  return {std::isfinite(a) && std::abs(a / aExact - 1.0) <= 0.02,
          "A = " + formatNumber(a, 4) + " (exact mean " + formatNumber(aExact, 4) + ")"};
}

// The default configuration with a JSON merge patch applied, through fromJson.
SkinModelConfig patched(const char* patch) {
  nlohmann::json j = SkinModelConfig{}.toJson();
  j.merge_patch(nlohmann::json::parse(patch));
  return SkinModelConfig::fromJson(j, "config.json");
}

Outcome configRejected(const char* patch, std::initializer_list<std::string_view> needles) {
  return errorContaining([&] { patched(patch); }, needles);
}

// The largest reflectance over the grid at the least and most absorbing corners of the box, by
// the exact and (with `tabulated`) the LUT path; holds when every value is finite and in [0, 1].
Outcome spectraWithin(const char* patch, bool tabulated = true) {
  return succeeds([&] {
    const SkinModel model(patched(patch), WavelengthGrid{});
    const TabulatedSkinModel fast(model, tabulated ? 64 : 2);
    const auto& c = model.config();
    double hi = 0;
    for (const SkinParameters& p : {SkinParameters{c.cm.min, 0.0, c.ch.min, 0.0},
                                    SkinParameters{c.cm.max, 1.0, c.ch.max, c.che.max}})
      for (const auto& r : {model.reflectance(p), fast.reflectance(p)})
        for (double v : r) {
          if (!(std::isfinite(v) && v >= 0.0 && v <= 1.0)) fail("R = ", v, " is outside [0, 1]");
          hi = std::max(hi, v);
        }
    return "max R " + formatNumber(hi, 4);
  });
}

// The multipole slab of the CLI's examples: σs' = 2 mm⁻¹, d = 1 mm, η = 1.4 on both faces.
SlabTotals slab(double sigmaA, PoleMode mode = PoleMode::Infinite) {
  const double a = boundaryA(1.4);
  return multipoleTotals({sigmaA, 2.0}, 1.0, a, a, PoleOptions{mode});
}

// The slab at σa against its σa = 0 limit (R + T = α'): holds within `tol`.
Outcome nearLimit(double sigmaA, double tol) {
  const SlabTotals s = slab(sigmaA), limit = slab(0.0);
  const bool holds = std::abs(s.R - limit.R) <= tol && std::abs(s.T - limit.T) <= tol;
  return {holds, "R " + formatNumber(s.R, 6) + ", T " + formatNumber(s.T, 6)};
}

const SkinModel& defaultModel() {
  static const SkinModel model(SkinModelConfig{}, WavelengthGrid{});
  return model;
}

// The profile at 650 nm (grid index 54) of the default parameters at one radius.
double profileAt(double radius, int qSamples) {
  const std::array<double, 1> r = {radius};
  return defaultModel()
      .profile(SkinParameters{}, 54, r, SkinModel::ProfileQuadrature{qSamples, 0})
      .at(0);
}

const QStringList kProfileArgs = {"model",     "profile", "--cm",         "0.0135", "--betam",
                                  "0.5",       "--ch",    "0.07",         "--che",  "0.25",
                                  "--samples", "3",       "--wavelength", "650"};

std::string configFile(const char* name, const char* patch) {
  nlohmann::json j = SkinModelConfig{}.toJson();
  j.merge_patch(nlohmann::json::parse(patch));
  const auto path = scratchDir() / name;
  std::ofstream(path) << j.dump(2);
  return path.string();
}

std::vector<Case> fresnelCases() {
  const char* subject = "diffuse Fresnel Fdr(η), A = (1 + Fdr)/(1 − Fdr)";
  const char* fits = "accepted; A within 2 % of the exact Fresnel mean";
  const char* refused = "error naming η and the range [0.45, 2.3]";
  auto rejected = [](double eta) {
    return errorContaining([=] { boundaryA(eta); },
                           {formatNumber(eta, 6), "[0.45, 2.3]", "diffuse-Fresnel fit"});
  };
  return {
      {subject, "η = 2.3 (largest accepted)", fits, [] { return fitHolds(2.3); }},
      {subject, "η = 2.31 (first rejected)", refused, [=] { return rejected(2.31); }},
      {subject, "η = 5 (was R = −0.246)", refused, [=] { return rejected(5.0); }},
      {subject, "η = 0.45 (smallest accepted)", fits, [] { return fitHolds(0.45); }},
      {subject, "η = 0.44 (first rejected)", refused, [=] { return rejected(0.44); }},
      {subject, "η = 1e-300", refused, [=] { return rejected(1e-300); }},
  };
}

std::vector<Case> configCases() {
  const char* subject = "model configuration";
  return {
      {subject, "layers.eta_epidermis = 5 (top face η = 5)",
       "error naming the keys and [0.45, 2.3]",
       [] {
         return configRejected(
             R"({"layers": {"eta_epidermis": 5}})",
             {"config.json", "layers.eta_epidermis / layers.eta_outside = 5", "[0.45, 2.3]"});
       }},
      {subject, "layers.eta_outside = 1e-300", "error naming layers.eta_outside",
       [] {
         return configRejected(R"({"layers": {"eta_outside": 1e-300}})",
                               {"layers.eta_outside = 1.4e+300"});
       }},
      {subject, "top face η = 2.3 (largest accepted)", "every R in [0, 1], exact and tabulated",
       [] { return spectraWithin(R"({"layers": {"eta_epidermis": 2.3, "eta_dermis": 2.3}})"); }},
      {subject, "epidermis/dermis η = 0.45 (smallest accepted)",
       "every R in [0, 1], exact and tabulated",
       [] { return spectraWithin(R"({"layers": {"eta_dermis": 3.1111111111}})"); }},
      {subject, "epidermis/dermis η = 0.4375 (eta_dermis = 3.2)", "error naming layers.eta_dermis",
       [] {
         return configRejected(R"({"layers": {"eta_dermis": 3.2}})",
                               {"layers.eta_epidermis / layers.eta_dermis = 0.4375"});
       }},
      {subject, "baseline.a = b = 0, cm_min = ch_min = 0 (σa = 0 in the box)",
       "error naming baseline.a",
       [] {
         return configRejected(
             R"({"baseline": {"a": 0, "b": 0}, "ranges": {"cm_min": 0, "ch_min": 0}})",
             {"baseline.a = 0", "positive"});
       }},
      {subject, "baseline.a = 1e-9, b = 0, cm_min = ch_min = 0 (least absorbing accepted)",
       "every R in [0, 1], exact and tabulated",
       [] {
         return spectraWithin(
             R"({"baseline": {"a": 1e-9, "b": 0}, "ranges": {"cm_min": 0, "ch_min": 0}})");
       }},
      {subject, "melanin.eumelanin_exponent = 300 (λ^300 overflows)",
       "error naming the key, never a NaN",
       [] {
         return errorContaining(
             [] { SkinModel(patched(R"({"melanin": {"eumelanin_exponent": 300}})"), {}); },
             {"melanin.eumelanin_exponent"});
       }},
      {subject, "diffusion.pole_tolerance = 1e-300", "error naming the key and [1e-15, 1)",
       [] {
         return configRejected(R"({"diffusion": {"pole_tolerance": 1e-300}})",
                               {"diffusion.pole_tolerance = 1e-300", "[1e-15, 1)"});
       }},
      {subject, "diffusion.poles = 20000 (largest accepted)", "a spectrum in [0, 1]",
       [] { return spectraWithin(R"({"diffusion": {"poles": 20000}})", false); }},
      {subject, "diffusion.poles = 20001 (first rejected)", "error naming diffusion.poles",
       [] { return configRejected(R"({"diffusion": {"poles": 20001}})", {"diffusion.poles"}); }},
      {subject, "diffusion.poles = 2000000000 (hung model spectrum)",
       "error naming diffusion.poles",
       [] {
         return configRejected(R"({"diffusion": {"poles": 2000000000}})",
                               {"diffusion.poles", "0 to 20000"});
       }},
      {subject, "diffusion.poles = 4294967297 (ran as 1)", "error naming diffusion.poles",
       [] {
         return configRejected(R"({"diffusion": {"poles": 4294967297}})",
                               {"diffusion.poles", "4294967297"});
       }},
  };
}

std::vector<Case> diffusionCases() {
  const char* closed = "multipole slab, closed form (σs' = 2, d = 1, η = 1.4)";
  const char* adaptive = "multipole slab, adaptive pole sum";
  return {
      {closed, "σa = 1e-300", "the σa = 0 limit R = T = 0.5 (to 1e-7)",
       [] { return nearLimit(1e-300, 1e-7); }},
      {closed, "σa = 1e-24", "the σa = 0 limit (to 1e-7), no digits lost to cancellation",
       [] { return nearLimit(1e-24, 1e-7); }},
      {closed, "σa = 1e-12", "within 1e-5 of the σa = 0 limit",
       [] { return nearLimit(1e-12, 1e-5); }},
      {closed, "σa = 1e300", "R finite, in [0, 1e-6]",
       [] { return within(slab(1e300).R, 0, 1e-6); }},
      {adaptive, "σa = 1e-300 (was R 1.0 / T 0.0 with a flag)",
       "error: the sum needs more pairs than its cap; use the closed form",
       [] {
         return errorContaining([] { slab(1e-300, PoleMode::Adaptive); },
                                {"adaptive pole sum", "cap", "\"infinite\""});
       }},
      {adaptive, "σa = 1e-12 (was 0.421 against 0.406)", "error naming the cap",
       [] {
         return errorContaining([] { slab(1e-12, PoleMode::Adaptive); },
                                {"adaptive pole sum", "1e-12"});
       }},
      {adaptive, "σa = 1e-8 (under the cap)", "R within 1e-6 of the closed form",
       [] {
         const double closedR = slab(1e-8).R;
         return within(slab(1e-8, PoleMode::Adaptive).R, closedR - 1e-6, closedR + 1e-6);
       }},
  };
}

std::vector<Case> profileCases() {
  const char* subject = "radial profile R(r) (650 nm)";
  return {
      {subject, "r = 1000 mm (largest accepted)", "R finite, in [0, 1e-6]",
       [] { return within(profileAt(1000.0, 1024), 0, 1e-6); }},
      {subject, "r = 1e308 mm", "error naming the radius and 1000 mm",
       [] {
         return errorContaining([] { profileAt(1e308, 1024); }, {"1e+308 mm is above 1000 mm"});
       }},
      {subject, "2^19 q samples (largest accepted), r = 0.5 mm", "R finite, in (0, 10]",
       [] { return within(profileAt(0.5, 1 << 19), 1e-9, 10, 4); }},
      {subject, "2^19 + 1 q samples", "error naming the count and 524288",
       [] {
         return errorContaining([] { profileAt(0.5, (1 << 19) + 1); },
                                {"524289 q samples", "524288"});
       }},
  };
}

std::vector<Case> cliCases() {
  const char* diffusion = "skinstudio model diffusion";
  const char* profile = "skinstudio model profile";
  const QStringList slabArgs = {"model", "diffusion", "--sigma-s-prime", "2", "--thickness", "1"};
  return {
      {diffusion, "--eta-top 10 (was R = 3226)", "exit 2 naming --eta-top",
       [=] {
         return runCli(slabArgs + QStringList{"--sigma-a", "0.01", "--eta-top", "10"}, 2,
                       "--eta-top = 10 is outside");
       }},
      {diffusion, "--eta-top 1e-300 (printed nulls)", "exit 2 naming --eta-top",
       [=] {
         return runCli(slabArgs + QStringList{"--sigma-a", "0.01", "--eta-top", "1e-300"}, 2,
                       "--eta-top = 1e-300 is outside");
       }},
      {diffusion, "--poles 2e9", "exit 2 naming --poles",
       [=] {
         return runCli(slabArgs + QStringList{"--sigma-a", "0.01", "--poles", "2e9"}, 2, "--poles");
       }},
      {diffusion, "--poles adaptive --sigma-a 1e-300", "exit 1: the cap, and what to use",
       [=] {
         return runCli(slabArgs + QStringList{"--sigma-a", "1e-300", "--poles", "adaptive"}, 1,
                       "adaptive pole sum");
       }},
      {profile, "--q-samples 3e9 (reported −2147483648)", "exit 2 naming --q-samples",
       [] {
         return runCli(kProfileArgs + QStringList{"--r-max", "1", "--q-samples", "3e9"}, 2,
                       "--q-samples");
       }},
      {profile, "--q-samples 16.9 (ran as 16)", "exit 2 naming --q-samples",
       [] {
         return runCli(kProfileArgs + QStringList{"--r-max", "1", "--q-samples", "16.9"}, 2,
                       "--q-samples");
       }},
      {profile, "--r-max 1e308 (overflowed before dividing)", "exit 2 naming --r-max",
       [] {
         return runCli(kProfileArgs + QStringList{"--r-max", "1e308"}, 2, "--r-max");
       }},
      {"skinstudio model spectrum", "--config with diffusion.poles = 2000000000 (hung)",
       "exit 1 naming the file and diffusion.poles",
       [] {
         const std::string file =
             configFile("poles-2e9.json", R"({"diffusion": {"poles": 2000000000}})");
         return runCli({"model", "spectrum", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07",
                        "--che", "0.25", "--config", QString::fromStdString(file)},
                       1, "diffusion.poles");
       }},
      {"skinstudio model spectrum", "--config with melanin.eumelanin_exponent = 300",
       "exit 1 naming the file and the key",
       [] {
         const std::string file =
             configFile("exponent-300.json", R"({"melanin": {"eumelanin_exponent": 300}})");
         return runCli({"model", "spectrum", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07",
                        "--che", "0.25", "--config", QString::fromStdString(file)},
                       1, "exponent-300.json: model configuration: melanin.eumelanin_K");
       }},
  };
}

}  // namespace

std::vector<Case> modelCases() {
  std::vector<Case> out;
  for (auto part : {fresnelCases, configCases, diffusionCases, profileCases, cliCases})
    for (Case& c : part()) out.push_back(std::move(c));
  return out;
}

}  // namespace skin::hard
