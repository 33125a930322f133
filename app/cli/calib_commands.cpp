// skinstudio chart detect | calibrate response|metamer|illuminant: the rig calibrations of the
// paper's Appendix A and C (docs/calibration.md, docs/cli.md).
#include <chrono>
#include <cmath>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/calib/calibration.h"
#include "core/calib/chart.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "core/calib/response.h"
#include "core/color/colorimetry.h"
#include "core/util/atomic_file.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin::cli {
namespace {

const Option kCorners{"corners", "x1,y1,...,x4,y4",
                      "chart placement by hand: centres of patches 1, 6, 24 and 19 (pixels)", ""};
const Option kSaturation{"saturation", "LEVEL", "a value at or above this marks a patch saturated",
                         "1"};
const Option kRigOut{"output", "FILE", "the rig profile to write (may be the --rig file)", "", 'o'};

ChartOptions chartOptions(const Args& a) {
  ChartOptions o;
  o.saturationLevel = a.number("saturation");
  if (!(o.saturationLevel > 0)) throw UsageError("--saturation: expected a positive level");
  return o;
}

std::optional<std::array<double, 8>> cornersOf(const Args& a) {
  if (!a.has("corners")) return std::nullopt;
  try {
    return parseChartCorners(a.value("corners"));
  } catch (const Error& e) {
    throw UsageError(std::string("--corners: ") + e.what());
  }
}

ChartSample sampleImage(const std::filesystem::path& file, const Args& a) {
  const Image image = readImage(file);
  const auto corners = cornersOf(a);
  return corners ? sampleChart(image, *corners, chartOptions(a), file.string())
                 : detectChart(image, chartOptions(a), file.string());
}

// --- chart detect ----------------------------------------------------------------------------

nlohmann::json runChartDetect(const Args& a) {
  // The rig profile may be its own output: a calibration updates it and appends its record.
  a.requireSafeOutput({"chart", "shots", "truth"});
  const std::filesystem::path file = a.positional().at(0);
  const ChartSample s = sampleImage(file, a);
  nlohmann::json out = s.toJson();
  out["image"] = file.string();
  out["image_sha256"] = sha256File(file);
  if (auto path = a.get("output")) {
    const std::filesystem::path p = *path;
    writeFileAtomic(p, p.extension() == ".csv" ? s.toCsv() : jsonText(out, 2) + "\n");
    out["output"] = p.string();
  }
  return out;
}

std::string chartText(const nlohmann::json& r) {
  std::ostringstream o;
  o << r["image"].get<std::string>() << ": chart by " << r["method"].get<std::string>() << ", "
    << r["saturated_patches"].get<int>() << " saturated patches\n";
  for (const auto& p : r["patches"])
    o << "  " << p["index"].get<int>() << ": " << formatNumber(p["rgb"][0].get<double>(), 5) << " "
      << formatNumber(p["rgb"][1].get<double>(), 5) << " "
      << formatNumber(p["rgb"][2].get<double>(), 5)
      << (p["saturated"].get<bool>() ? "  saturated" : "") << "\n";
  return o.str();
}

// A calibration's warnings, one line each: a doubtful result is never printed as a clean one.
std::string warningsText(const nlohmann::json& r) {
  std::string out;
  if (r.contains("warnings"))
    for (const auto& w : r["warnings"]) out += "warning: " + w.get<std::string>() + "\n";
  return out;
}

// --- calibrate response ----------------------------------------------------------------------

nlohmann::json runResponse(const Args& a) {
  a.requireSafeOutput({"chart", "shots", "truth"});
  RigProfile rig = rigProfileOf(a);
  ResponseOptions o;
  o.blackLevel = a.number("black-level");
  o.fullScale = chartOptions(a).saturationLevel;
  o.minSignal = a.number("min-signal");
  o.maxSignal = a.number("max-signal");
  if (!(o.minSignal > 0 && o.minSignal < o.maxSignal && o.maxSignal <= 1))
    throw UsageError("--min-signal, --max-signal: expected 0 < min < max <= 1");
  std::vector<std::filesystem::path> inputs;
  const auto shots = readChartSeries(a.value("shots"), cornersOf(a), chartOptions(a), &inputs);
  const ResponseFit fit = fitResponse(shots, rig, o);
  rig.gamma = fit.gamma;
  // LED intensities share one reference (W57 = 1): a series without W57 joins the profile's
  // earlier values through its own reference LED, or is refused.
  double scale = 1;
  if (fit.reference != "W57") {
    const auto known = rig.ledIntensities.find(fit.reference);
    if (known == rig.ledIntensities.end())
      fail(a.value("shots"), ": the series has no W57 shots and the rig profile no intensity for ",
           fit.reference, " to relate its LEDs to W57; include W57 in the series");
    scale = known->second;
  }
  for (const auto& [led, alpha] : fit.alpha) rig.ledIntensities[led] = alpha * scale;
  if (a.get("rig")) inputs.push_back(*a.get("rig"));
  rig.provenance.push_back(provenanceEntry("response", inputs,
                                           {{"black_level", o.blackLevel},
                                            {"signal_range", {o.minSignal, o.maxSignal}},
                                            {"reference", fit.reference}},
                                           fit.toJson(), fit.warnings));
  rig.save(a.value("output"));
  nlohmann::json out = fit.toJson();
  out["output"] = a.value("output");
  out["rig_sha256"] = rig.hash();
  return out;
}

std::string responseText(const nlohmann::json& r) {
  std::ostringstream o;
  o << "gamma R G B: " << formatNumber(r["gamma"][0].get<double>(), 4) << " "
    << formatNumber(r["gamma"][1].get<double>(), 4) << " "
    << formatNumber(r["gamma"][2].get<double>(), 4) << "\nLED intensities ("
    << r["reference"].get<std::string>() << " = 1):";
  for (const auto& [led, v] : r["alpha"].items())
    o << " " << led << "=" << formatNumber(v.get<double>(), 4);
  o << "\nresidual (log): rms " << formatNumber(r["rms_log_residual"].get<double>(), 3) << ", max "
    << formatNumber(r["max_log_residual"].get<double>(), 3) << " over "
    << r["points_used"].get<int>() << " values (" << r["left_out_saturated"].get<int>()
    << " saturated and " << r["left_out_range"].get<int>() << " out of range left out)\n"
    << warningsText(r) << "wrote " << r["output"].get<std::string>() << "\n";
  return o.str();
}

// --- calibrate metamer -----------------------------------------------------------------------

nlohmann::json runMetamer(const Args& a) {
  a.requireSafeOutput({"chart", "shots", "truth"});
  RigProfile rig = rigProfileOf(a);
  MetamerOptions o;
  o.leds = splitList(a.value("leds"));
  const std::vector<double> w = parseNumberList(a.value("weights"), ',', 2, "--weights");
  o.cameraWeight = w[0];
  o.perceptualWeight = w[1];
  const double starts = a.number("starts");
  if (!(starts >= 0 && starts <= 1000 && starts == std::floor(starts)))
    throw UsageError("--starts: expected a whole number 0..1000");
  o.starts = static_cast<int>(starts);
  o.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  o.whiteLevel = a.number("white-level");
  o.check();  // LEDs listed twice, weights out of range: before any fit
  const MetamerResult m = fitMetamer(rig, o);
  const std::vector<MetamerResult> ranked = rankMetamerSubsets(rig, o);
  rig.metamerWeights = m.weights;
  rig.broadband = "d65-metamer";
  rig.blueMixDelta = m.recommendedDelta;
  std::vector<std::filesystem::path> inputs;
  if (a.get("rig")) inputs.push_back(*a.get("rig"));
  nlohmann::json residuals = {{"delta_e00_mean", m.meanDeltaE00},
                              {"delta_e00_max", m.maxDeltaE00},
                              {"camera_rms", m.cameraRms},
                              {"objective", m.objective}};
  rig.provenance.push_back(provenanceEntry("metamer", inputs,
                                           {{"leds", o.leds},
                                            {"weights", {o.cameraWeight, o.perceptualWeight}},
                                            {"starts", o.starts},
                                            {"seed", o.seed}},
                                           residuals, m.warnings));
  rig.save(a.value("output"));
  nlohmann::json out = m.toJson();
  nlohmann::json ranking = nlohmann::json::array();
  for (const auto& r : ranked)
    ranking.push_back({{"leds", r.leds},
                       {"delta_e00_mean", r.meanDeltaE00},
                       {"delta_e00_max", r.maxDeltaE00},
                       {"camera_rms", r.cameraRms}});
  out["ranking"] = ranking;
  out["output"] = a.value("output");
  out["rig_sha256"] = rig.hash();
  return out;
}

std::string metamerText(const nlohmann::json& r) {
  std::ostringstream o;
  o << "weights:";
  for (const auto& [led, v] : r["weights"].items())
    o << " " << led << "=" << formatNumber(v.get<double>(), 4);
  o << "\ndrive:  ";
  for (const auto& [led, v] : r["drive"].items())
    o << " " << led << "=" << formatNumber(v.get<double>(), 4);
  o << "\nchart under D65 vs the metamer: dE00 mean "
    << formatNumber(r["delta_e00"]["mean"].get<double>(), 3) << ", max "
    << formatNumber(r["delta_e00"]["max"].get<double>(), 3) << "; camera RMS "
    << formatNumber(r["camera_rms"].get<double>(), 3) << "; CCT "
    << formatNumber(r["cct_kelvin"].get<double>(), 5)
    << " K\nrestarts agreeing: " << r["multistart"]["agreeing"].get<int>() << " of "
    << r["multistart"]["starts"].get<int>() << "\nblue mix: delta "
    << formatNumber(r["blue_mix"]["delta"].get<double>(), 3) << ", blue drive "
    << formatNumber(r["blue_mix"]["blue_drive"].get<double>(), 3) << "\nLED subsets (Fig. 19):\n";
  for (const auto& s : r["ranking"]) {
    std::string leds;
    for (const auto& l : s["leds"]) leds += (leds.empty() ? "" : "+") + l.get<std::string>();
    o << "  " << leds << ": dE00 mean " << formatNumber(s["delta_e00_mean"].get<double>(), 3)
      << ", max " << formatNumber(s["delta_e00_max"].get<double>(), 3) << "\n";
  }
  o << warningsText(r) << "wrote " << r["output"].get<std::string>() << "\n";
  return o.str();
}

// --- calibrate illuminant --------------------------------------------------------------------

nlohmann::json runIlluminant(const Args& a) {
  a.requireSafeOutput({"chart", "shots", "truth"});
  a.requireSafeOutput({"chart", "shots", "truth"}, "write-rig");
  const std::filesystem::path chart = a.value("chart");
  IlluminantOptions o;
  o.method = a.value("method");
  if (o.method != "ga" && o.method != "basis") throw UsageError("--method: expected ga or basis");
  o.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  o.generations = static_cast<int>(a.wholeNumber("generations", 1, 1e6));
  o.basisSize = static_cast<int>(a.wholeNumber("basis-size", 4, 41));
  o.smoothness = a.number("smoothness");
  if (!(o.smoothness >= 0)) throw UsageError("--smoothness: expected a number >= 0");
  const ChartSample patches =
      chart.extension() == ".csv" ? readChartCsv(chart) : sampleImage(chart, a);
  if (patches.saturatedCount() > 0)
    fail(chart.string(), ": ", patches.saturatedCount(),
         " chart patches are saturated; recovery needs an unclipped chart (lower the exposure)");
  const std::vector<Vec3> rgb = patches.rgb();
  const nlohmann::json sample = {{"method", patches.method}, {"corners", patches.corners}};
  const RigProfile rig = rigProfileOf(a);
  // Luther unless told: the Antera's camera is colorimetric and its sensitivities unknown.
  // "rig" is the rig profile's camera, with its response γ; any other camera is taken as linear.
  const std::string camera = a.get("camera").value_or("luther");
  o.camera = camera == "rig" ? rig.camera : camera;
  o.gamma = camera == "rig" ? rig.gamma : Vec3(1, 1, 1);
  if (a.has("gamma")) {
    const auto g = parseNumberList(a.value("gamma"), ',', 3, "--gamma");
    for (double v : g)
      if (!(v > 0)) throw UsageError("--gamma: expected three positive numbers");
    o.gamma = Vec3(g[0], g[1], g[2]);
  }
  TerminalProgress progress;
  JobContext ctx;
  ctx.progress = progress.callback();
  ctx.stage = "recovering the illuminant (" + o.method + ")";
  const auto t0 = std::chrono::steady_clock::now();
  const IlluminantResult r = recoverIlluminant(rgb, o, ctx);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ostringstream csv;
  csv.precision(9);
  csv << "wavelength_nm,recovered\n";
  for (std::size_t i = 0; i < r.spectrum.values.size(); ++i)
    csv << r.spectrum.grid.at(i) << "," << r.spectrum.values[i] << "\n";
  const std::filesystem::path output = a.value("output");
  writeFileAtomic(output, csv.str());
  nlohmann::json out = r.toJson();
  out["seconds"] = seconds;
  out["chart"] = chart.string();
  out["chart_sample"] = sample;
  out["output"] = output.string();
  if (auto truth = a.get("truth")) {
    const Spectrum known = *truth == "broadband"
                               ? rig.broadbandSpectrum(r.spectrum.grid)
                               : loadIlluminant(*truth, r.spectrum.grid, OutsideRange::Zero);
    const IlluminantScore s = scoreIlluminant(r.spectrum, known);
    out["score"] = {{"truth", *truth},
                    {"spectral_rmse", s.spectralRmse},
                    {"xy_error", s.chromaticityError},
                    {"chart_delta_e00_mean", s.meanDeltaE00},
                    {"chart_delta_e00_max", s.maxDeltaE00}};
  }
  if (auto rigOut = a.get("write-rig")) {
    RigProfile updated = rig;
    updated.anteraIlluminant = std::filesystem::absolute(output).string();
    std::vector<std::filesystem::path> inputs = {chart};
    if (a.get("rig")) inputs.push_back(*a.get("rig"));
    updated.provenance.push_back(
        provenanceEntry("illuminant", inputs,
                        {{"method", o.method},
                         {"camera", o.camera},
                         {"seed", o.seed},
                         {"output", output.string()},
                         {"output_sha256", sha256File(output)}},
                        {{"rms_residual", r.rmsResidual},
                         {"determinable_at_1_percent", r.determinableAt1Percent},
                         {"negative_values_clamped", r.negativeValuesClamped}},
                        r.warnings));
    updated.save(*rigOut);
    out["rig"] = *rigOut;
    out["rig_sha256"] = updated.hash();
  }
  return out;
}

std::string illuminantText(const nlohmann::json& r) {
  std::ostringstream o;
  o << "recovered by " << r["method"].get<std::string>() << " (camera "
    << r["camera"].get<std::string>() << ") in " << formatNumber(r["seconds"].get<double>(), 3)
    << " s: residual " << formatNumber(r["rms_residual"].get<double>(), 3) << " of the white, "
    << r["determinable_at_1_percent"].get<int>() << " of " << r["singular_values"].size()
    << " spectral degrees of freedom above 1 % (the rest comes from the smoothness prior)\n";
  if (r.contains("score"))
    o << "against " << r["score"]["truth"].get<std::string>() << ": spectral RMSE "
      << formatNumber(r["score"]["spectral_rmse"].get<double>(), 3) << ", xy error "
      << formatNumber(r["score"]["xy_error"].get<double>(), 3) << ", chart dE00 mean "
      << formatNumber(r["score"]["chart_delta_e00_mean"].get<double>(), 3) << "\n";
  o << warningsText(r) << "wrote " << r["output"].get<std::string>() << "\n";
  return o.str();
}

}  // namespace

std::vector<Command> calibCommands() {
  std::vector<Command> out;
  out.push_back({{"chart", "detect"},
                 "find a ColorChecker Classic in a photograph and sample its 24 patches",
                 "IMG",
                 "Finds the chart with OpenCV's mcc detector (or takes --corners) and prints each "
                 "patch's trimmed mean of its inner area in the image's own values. -o writes the "
                 "result as JSON, or CSV when the name ends in .csv.",
                 {kCorners,
                  kSaturation,
                  {"output", "FILE", "also write the patches (.json or .csv)", "", 'o'}},
                 1,
                 1,
                 runChartDetect,
                 chartText});
  out.push_back({{"calibrate", "response"},
                 "camera response gamma and LED intensities from chart shots (Appendix A)",
                 "",
                 "Reads a chart series (a folder with manifest.json, as `skinstudio simulate "
                 "chart-series` writes, or the manifest) of the chart under each LED at several "
                 "drive levels, fits DG = g (t a s)^gamma per channel and writes gamma and the LED "
                 "intensities into the rig profile with a provenance record.",
                 {{"shots", "DIR|MANIFEST", "the chart series", ""},
                  kCorners,
                  kSaturation,
                  {"black-level", "V", "subtracted from every value", "0"},
                  {"min-signal", "V", "values below are left out", "0.02"},
                  {"max-signal", "V", "values above are left out", "0.9"},
                  kRig,
                  kRigOut},
                 0,
                 0,
                 runResponse,
                 responseText});
  out.push_back(
      {{"calibrate", "metamer"},
       "the D65 metamer: LED weights minimising the camera and perceptual terms (Appendix A)",
       "",
       "Solves Eq. 4-6 for non-negative LED weights (exact NNLS start over every LED subset, "
       "bounded Levenberg-Marquardt, confirmed by random restarts), ranks the RGBW subsets of "
       "Fig. 19, recommends the blue-mix delta, and writes the weights into the rig profile.",
       {{"leds", "LIST", "LEDs to mix", "W27,W40,W57,Red,Green,Blue"},
        {"weights", "wc,wh", "camera and perceptual weights", "100,1"},
        {"starts", "N", "random restarts", "20"},
        {"seed", "N", "restart seed", "1"},
        {"white-level", "V", "the broadband shot's white green, for the blue-mix advice", "0.8"},
        kRig,
        kRigOut},
       0,
       0,
       runMetamer,
       metamerText});
  out.push_back(
      {{"calibrate", "illuminant"},
       "recover an unknown light from one chart photograph (Appendix C)",
       "",
       "With --camera luther (the default) the camera is taken to be colorimetric (CSS = M * "
       "CMF, M unknown), as the paper does for the Antera; --camera rig uses the rig profile's "
       "camera and response, a name or file gives sensitivities. --method ga is the paper's "
       "genetic algorithm, basis a B-spline basis with a "
       "smoothness term. --truth scores the result against a known spectrum.",
       {{"chart", "IMG|CSV", "the chart photograph, or patch values (chart detect -o x.csv)", ""},
        kCorners,
        kSaturation,
        {"camera", "luther|rig|NAME|FILE", "the camera: colorimetric, the rig's, or sensitivities",
         "luther"},
        {"gamma", "R,G,B", "the camera response (default: the rig's with --camera rig, else 1)",
         ""},
        {"method", "ga|basis", "recovery method", "basis"},
        {"seed", "N", "GA seed", "1"},
        {"generations", "N", "GA generations", "400"},
        {"basis-size", "K", "B-spline basis functions", "20"},
        {"smoothness", "L", "basis smoothness weight", "0.001"},
        {"truth", "SPECTRUM|broadband",
         "score against this spectrum (name, file, or the rig's broadband light)", ""},
        {"write-rig", "FILE", "write the rig profile with this light as the Antera illuminant", ""},
        kRig,
        {"output", "FILE", "the recovered spectrum (CSV)", "", 'o'}},
       0,
       0,
       runIlluminant,
       illuminantText});
  return out;
}

}  // namespace skin::cli
