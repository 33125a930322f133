// skinstudio chart detect | calibrate response|metamer|illuminant: the rig calibrations of the
// paper's Appendix A and C (docs/calibration.md, docs/cli.md).
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/calib/chart.h"
#include "core/util/atomic_file.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"
#include "core/workflows/calibrate_workflow.h"

namespace skin::cli {
namespace {

const Option kCorners{"corners", "x1,y1,...,x4,y4",
                      "chart placement by hand: centres of patches 1, 6, 24 and 19 (pixels)", ""};
const Option kSaturation{"saturation", "LEVEL", "a value at or above this marks a patch saturated",
                         formatNumber(ChartOptions{}.saturationLevel)};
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

// "W27,W40,..." for --help.
std::string joined(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ",") + i;
  return out;
}

// A list of numbers on the command line; a bad one is a usage error naming the option.
std::vector<double> numberList(const std::string& text, std::size_t count, const char* what) {
  try {
    return parseNumberList(text, ',', count, what);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

// --- chart detect ----------------------------------------------------------------------------

nlohmann::json runChartDetect(const Args& a) {
  // The rig profile may be its own output: a calibration updates it and appends its record.
  a.requireSafeOutput({"chart", "shots", "truth"});
  const std::filesystem::path file = a.positional().at(0);
  const ChartSample s = workflows::sampleChartPhoto(file, cornersOf(a), chartOptions(a));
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
  const RigProfile rig = rigProfileOf(a);
  workflows::CalibrateResponseOptions o;
  o.response.blackLevel = a.number("black-level");
  o.response.minSignal = a.number("min-signal");
  o.response.maxSignal = a.number("max-signal");
  if (!(o.response.minSignal > 0 && o.response.minSignal < o.response.maxSignal &&
        o.response.maxSignal <= 1))
    throw UsageError("--min-signal, --max-signal: expected 0 < min < max <= 1");
  o.chart = chartOptions(a);
  o.corners = cornersOf(a);
  o.shots = a.value("shots");
  o.rigFile = a.get("rig");
  o.output = a.value("output");
  CliJob job("calibrating the response");
  return workflows::calibrateResponse(rig, o, job.ctx).toJson();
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
  const RigProfile rig = rigProfileOf(a);
  workflows::CalibrateMetamerOptions o;
  o.metamer.leds = splitList(a.value("leds"));
  const std::vector<double> w = numberList(a.value("weights"), 2, "--weights");
  o.metamer.cameraWeight = w[0];
  o.metamer.perceptualWeight = w[1];
  o.metamer.starts = static_cast<int>(a.wholeNumber("starts", 0, MetamerOptions::kMaxStarts));
  o.metamer.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  o.metamer.whiteLevel = a.number("white-level");
  o.rigFile = a.get("rig");
  o.output = a.value("output");
  CliJob job("fitting the D65 metamer");
  return workflows::calibrateMetamer(rig, o, job.ctx).toJson();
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
  workflows::CalibrateIlluminantOptions o;
  o.chart = a.value("chart");
  IlluminantOptions& io = o.illuminant;
  io.method = a.value("method");
  if (io.method != "ga" && io.method != "basis") throw UsageError("--method: expected ga or basis");
  io.seed = static_cast<std::uint64_t>(a.wholeNumber("seed", 0, 9e15));
  io.generations = static_cast<int>(a.wholeNumber("generations", 1, 1e6));
  io.basisSize = static_cast<int>(a.wholeNumber("basis-size", 4, 41));
  io.smoothness = a.number("smoothness");
  if (!(io.smoothness >= 0)) throw UsageError("--smoothness: expected a number >= 0");
  o.chartOptions = chartOptions(a);
  o.corners = cornersOf(a);
  const RigProfile rig = rigProfileOf(a);
  o.camera = a.get("camera").value_or("luther");
  if (a.has("gamma")) {
    const auto g = numberList(a.value("gamma"), 3, "--gamma");
    for (double v : g)
      if (!(v > 0)) throw UsageError("--gamma: expected three positive numbers");
    o.gamma = Vec3(g[0], g[1], g[2]);
  }
  o.truth = a.get("truth");
  o.writeRig = a.get("write-rig");
  o.rigFile = a.get("rig");
  o.output = a.value("output");
  CliJob job("recovering the illuminant (" + io.method + ")");
  return workflows::calibrateIlluminant(rig, o, job.ctx).toJson();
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
  // The defaults shown in --help are the option structs' own.
  const ResponseOptions kResponse;
  const MetamerOptions kMetamer;
  const IlluminantOptions kIlluminant;
  const auto num = [](double v) { return formatNumber(v); };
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
                  {"black-level", "V", "subtracted from every value", num(kResponse.blackLevel)},
                  {"min-signal", "V", "values below are left out", num(kResponse.minSignal)},
                  {"max-signal", "V", "values above are left out", num(kResponse.maxSignal)},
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
       {{"leds", "LIST", "LEDs to mix", joined(kMetamer.leds)},
        {"weights", "wc,wh", "camera and perceptual weights",
         num(kMetamer.cameraWeight) + "," + num(kMetamer.perceptualWeight)},
        {"starts", "N", "random restarts", num(kMetamer.starts)},
        {"seed", "N", "restart seed", num(static_cast<double>(kMetamer.seed))},
        {"white-level", "V", "the broadband shot's white green, for the blue-mix advice",
         num(kMetamer.whiteLevel)},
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
         workflows::CalibrateIlluminantOptions{}.camera},
        {"gamma", "R,G,B", "the camera response (default: the rig's with --camera rig, else 1)",
         ""},
        {"method", "ga|basis", "recovery method", kIlluminant.method},
        {"seed", "N", "GA seed", num(static_cast<double>(kIlluminant.seed))},
        {"generations", "N", "GA generations", num(kIlluminant.generations)},
        {"basis-size", "K", "B-spline basis functions", num(kIlluminant.basisSize)},
        {"smoothness", "L", "basis smoothness weight", num(kIlluminant.smoothness)},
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
