// skinstudio simulate SCENE.json | simulate capture-pair: the capture simulator (docs/formats.md
// "Scene file", docs/simulator.md).
#include <cmath>
#include <iostream>
#include <set>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/util/parse.h"
#include "core/workflows/simulate_workflow.h"

namespace skin::cli {
namespace {

const Option kOut{"output", "DIR", "new folder for the shots, ground truth and manifest", "", 'o'};

std::string summaryText(const nlohmann::json& r) {
  std::ostringstream o;
  o << r["output"].get<std::string>() << ":";
  for (const auto& f : r["files"]) o << " " << f["file"].get<std::string>();
  o << "\neffects:";
  if (r["counters"]["effects_run"].empty()) o << " none";
  for (const auto& [k, v] : r["counters"]["effects_run"].items()) o << " " << k;
  if (r["fit"].value("fittable", true))
    o << "\nfit with: --white-level " << formatNumber(r["fit"]["white_level"].get<double>(), 4)
      << " --input-encoding " << r["fit"]["input_encoding"].get<std::string>() << "\n";
  else
    o << "\nnot for skinstudio fit as they are: " << r["fit"]["why"].get<std::string>() << "\n";
  return o.str();
}

// A list of numbers in an option ("480x320", "1,1,1"); a bad one is a usage error naming it.
std::vector<double> numberList(const Args& a, const char* option, char separator,
                               std::size_t count) {
  try {
    return parseNumberList(a.value(option), separator, count, std::string("--") + option);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

nlohmann::json runSimulation(workflows::SimulateOptions o, const Args& a) {
  o.output = a.value("output");
  CliJob job;
  return workflows::simulateWorkflow(o, job.ctx).toJson();
}

nlohmann::json runScene(const Args& a) {
  workflows::SimulateOptions o;
  o.scenePath = a.positional().at(0);
  return runSimulation(std::move(o), a);
}

nlohmann::json runChartSeries(const Args& a) {
  workflows::ChartSeriesOptions o;
  ChartSeriesSpec& spec = o.spec;
  if (auto rig = a.get("rig")) spec.scene.rig = RigProfile::load(*rig);
  const std::vector<double> size = numberList(a, "size", 'x', 2);
  spec.width = static_cast<int>(requireWholeNumber(size[0], 16, 16384, "--size"));
  spec.height = static_cast<int>(requireWholeNumber(size[1], 16, 16384, "--size"));
  spec.scene.noiseSeed =
      static_cast<std::uint64_t>(requireWholeNumber(a.number("seed"), 0, 9e15, "--seed"));
  spec.scene.effects = effectsOf(a);
  spec.scene.camera.format = a.value("format");
  spec.scene.camera.whiteLevel = a.number("white-level");
  spec.scene.camera.exposureLight = a.value("exposure-light");
  const auto g = numberList(a, "gamma", ',', 3);
  spec.scene.camera.gamma = Vec3(g[0], g[1], g[2]);
  spec.leds = splitList(a.value("leds"));
  spec.intensities.clear();
  try {
    for (const auto& level : splitList(a.value("intensities")))
      spec.intensities.push_back(parseNumber(level, "--intensities"));
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  try {
    if (auto alpha = a.get("alpha")) spec.alpha = parseLedWeights(*alpha);
  } catch (const Error& e) {
    throw UsageError(std::string("--alpha: ") + e.what());
  }
  o.output = a.value("output");
  CliJob job("rendering chart shots");
  return workflows::chartSeriesWorkflow(o, job.ctx).toJson();
}

std::string chartSeriesText(const nlohmann::json& r) {
  std::ostringstream o;
  o << r["output"].get<std::string>() << ": " << r["shots"].size() << " chart shots";
  std::size_t clipped = 0;
  for (const auto& s : r["shots"]) clipped += s["clipped_pixels"].get<std::size_t>();
  if (clipped) o << " (" << clipped << " clipped pixels)";
  o << "\ncalibrate with: skinstudio calibrate response --shots " << r["output"].get<std::string>()
    << " -o rig.json\n";
  return o.str();
}

nlohmann::json runCapturePair(const Args& a) {
  workflows::SimulateOptions o;
  o.source = "capture-pair options";
  Scene& scene = o.scene;
  scene.subject = parseSubject(a.value("subject"));
  const auto whole = requireWholeNumber;
  const std::vector<double> size = numberList(a, "size", 'x', 2);
  scene.subject.width = static_cast<int>(whole(size[0], 8, 16384, "--size"));
  scene.subject.height = static_cast<int>(whole(size[1], 8, 16384, "--size"));
  scene.subject.seed = static_cast<std::uint64_t>(whole(a.number("seed"), 0, 9e15, "--seed"));
  scene.subject.skinType = static_cast<int>(whole(a.number("skin-type"), 1, 6, "--skin-type"));
  scene.subject.vein = a.has("vein");
  scene.subject.tattoo = a.has("tattoo");
  scene.noiseSeed = scene.subject.seed;
  scene.chartShot = true;
  if (auto rig = a.get("rig")) scene.rig = RigProfile::load(*rig);
  scene.camera.format = a.value("format");
  scene.renderMethod = a.value("method");
  if (scene.renderMethod != "lut" && scene.renderMethod != "exact")
    throw UsageError("--method: expected lut or exact");
  scene.effects = effectsOf(a);
  return runSimulation(std::move(o), a);
}

}  // namespace

std::set<Effect> effectsOf(const Args& a) {
  std::set<Effect> out;
  const std::string effects = a.value("effects");
  std::size_t start = 0;
  while (start < effects.size()) {
    const std::size_t comma = std::min(effects.find(',', start), effects.size());
    const std::string name = effects.substr(start, comma - start);
    try {
      if (!name.empty() && name != "none") out.insert(parseEffect(name));
    } catch (const Error& e) {
      throw UsageError(std::string("--effects: ") + e.what());
    }
    start = comma + 1;
  }
  return out;
}

std::vector<Command> simCommands() {
  // Defaults as the structs have them: one copy of each.
  const Scene scene;
  const SubjectSpec& subject = scene.subject;
  const ChartSeriesSpec series;
  auto joined = [](const auto& items) {
    std::string s;
    for (const auto& item : items) s += (s.empty() ? "" : ",") + formatNumber(item);
    return s;
  };
  const Vec3& gamma = series.scene.camera.gamma;
  std::string leds;
  for (const auto& led : series.leds) leds += (leds.empty() ? "" : ",") + led;
  std::vector<Command> out;
  out.push_back({{"simulate"},
                 "render a scene file's shots with exactly the effects it lists",
                 "SCENE.json",
                 "Writes the shots, the ground-truth maps (truth.exr) and manifest.json into a "
                 "new folder; the scene schema is in docs/formats.md.",
                 {kOut},
                 1,
                 1,
                 runScene,
                 summaryText});
  out.push_back(
      {{"simulate", "capture-pair"},
       "the rig's broadband and broadband+blue shots of a synthetic subject, and a chart shot",
       "",
       "Effects (comma separated, in any order; applied in physical order): sss, specular, "
       "shading, ao, colorchecker, defocus, vignetting, noise, clipping, response, "
       "quantisation. Effects not listed are not computed.",
       {{"subject", "face|patch|maps:FILE", "the ground truth", subject.kind},
        {"size", "WxH", "image size in pixels", concat(subject.width, "x", subject.height)},
        {"seed", "N", "subject and noise seed", concat(subject.seed)},
        {"skin-type", "1..6", "melanin preset (I to VI)", concat(subject.skinType)},
        {"vein", "", "patch: add a vein the model cannot represent", ""},
        {"tattoo", "", "patch: add a tattoo ring", ""},
        {"effects", "LIST", "effects to simulate", "none"},
        {"method", "lut|exact", "radiance from an interpolated camera LUT, or per pixel",
         scene.renderMethod},
        {"format", "exr|tiff|png|jpg", "image files", scene.camera.format},
        kRig,
        kOut},
       0,
       0,
       runCapturePair,
       summaryText});
  out.push_back(
      {{"simulate", "chart-series"},
       "a ColorChecker under each LED at several drive levels, for calibrate response",
       "",
       "Renders the chart filling the frame under each LED alone at each drive level at one "
       "exposure (--exposure-light), through the listed sensor effects (defocus, vignetting, "
       "noise, clipping, response, quantisation), and writes the shots and manifest.json "
       "(with the true gamma and LED intensities) into a new folder.",
       {{"leds", "LIST", "LEDs", leds},
        {"intensities", "LIST", "drive levels in (0, 1]", joined(series.intensities)},
        {"alpha", "LED=A,...", "true relative LED intensities (default 1 each)", ""},
        {"gamma", "R,G,B", "the camera response DG = linear^gamma (with the response effect)",
         joined(std::vector<double>{gamma[0], gamma[1], gamma[2]})},
        {"white-level", "V", "the exposure light's white green, as a fraction of full scale",
         formatNumber(series.scene.camera.whiteLevel)},
        {"exposure-light", "LIGHT", "the light that sets the exposure", "W57=1"},
        {"effects", "LIST", "sensor effects", "none"},
        {"size", "WxH", "image size in pixels", concat(series.width, "x", series.height)},
        {"seed", "N", "noise seed", concat(series.scene.noiseSeed)},
        {"format", "exr|tiff|png|jpg", "image files", series.scene.camera.format},
        kRig,
        kOut},
       0,
       0,
       runChartSeries,
       chartSeriesText});
  return out;
}

}  // namespace skin::cli
