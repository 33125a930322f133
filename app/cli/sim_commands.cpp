// skinstudio simulate SCENE.json | simulate capture-pair: the capture simulator (docs/formats.md
// "Scene file", docs/simulator.md).
#include <cmath>
#include <iostream>
#include <set>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/sim/sim_output.h"
#include "core/util/parse.h"

namespace skin::cli {
namespace {

const Option kOut{"output", "DIR", "new folder for the shots, ground truth and manifest", "", 'o'};

nlohmann::json summary(const std::filesystem::path& dir, const nlohmann::json& manifest) {
  nlohmann::json out = manifest;
  out["output"] = dir.string();
  return out;
}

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

nlohmann::json run(const Scene& scene, const std::filesystem::path& dir) {
  std::error_code ec;
  if (std::filesystem::exists(dir, ec))  // before the work, not after it
    fail(dir.string(), ": already exists; simulations are written to a new folder");
  const SkinModel model;
  TerminalProgress progress;
  JobContext ctx;
  ctx.progress = progress.callback();
  SimResult result = simulate(scene, model, ctx);
  return summary(dir, writeSimulation(dir, scene, result));
}

nlohmann::json runScene(const Args& a) {
  return run(Scene::load(a.positional().at(0)), a.value("output"));
}

nlohmann::json runChartSeries(const Args& a) {
  ChartSeriesSpec spec;
  if (auto rig = a.get("rig")) spec.scene.rig = RigProfile::load(*rig);
  const std::vector<double> size = parseNumberList(a.value("size"), 'x', 2, "--size");
  spec.width = static_cast<int>(requireWholeNumber(size[0], 16, 16384, "--size"));
  spec.height = static_cast<int>(requireWholeNumber(size[1], 16, 16384, "--size"));
  spec.scene.noiseSeed =
      static_cast<std::uint64_t>(requireWholeNumber(a.number("seed"), 0, 9e15, "--seed"));
  spec.scene.effects = effectsOf(a);
  spec.scene.camera.format = a.value("format");
  spec.scene.camera.whiteLevel = a.number("white-level");
  spec.scene.camera.exposureLight = a.value("exposure-light");
  const auto g = parseNumberList(a.value("gamma"), ',', 3, "--gamma");
  spec.scene.camera.gamma = Vec3(g[0], g[1], g[2]);
  spec.leds = splitList(a.value("leds"));
  spec.intensities.clear();
  for (const auto& level : splitList(a.value("intensities")))
    spec.intensities.push_back(parseNumber(level, "--intensities"));
  if (auto alpha = a.get("alpha")) spec.alpha = parseLedWeights(*alpha);
  // One validator for the scene part.
  spec.scene = Scene::fromJson(spec.scene.toJson(), "chart-series options");
  const std::filesystem::path dir = a.value("output");
  std::error_code ec;
  if (std::filesystem::exists(dir, ec))
    fail(dir.string(), ": already exists; chart series are written to a new folder");
  TerminalProgress progress;
  JobContext ctx;
  ctx.progress = progress.callback();
  ctx.stage = "rendering chart shots";
  nlohmann::json m = writeChartSeries(dir, spec, SkinModel(), ctx);
  m["output"] = dir.string();
  return m;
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
  Scene scene;
  scene.subject = parseSubject(a.value("subject"));
  const auto whole = requireWholeNumber;
  const std::vector<double> size = parseNumberList(a.value("size"), 'x', 2, "--size");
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
  const Scene checked = Scene::fromJson(scene.toJson(), "capture-pair options");  // one validator
  return run(checked, a.value("output"));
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
       {{"subject", "face|patch|maps:FILE", "the ground truth", "face"},
        {"size", "WxH", "image size in pixels", "512x512"},
        {"seed", "N", "subject and noise seed", "1"},
        {"skin-type", "1..6", "melanin preset (I to VI)", "2"},
        {"vein", "", "patch: add a vein the model cannot represent", ""},
        {"tattoo", "", "patch: add a tattoo ring", ""},
        {"effects", "LIST", "effects to simulate", "none"},
        {"method", "lut|exact", "radiance from an interpolated camera LUT, or per pixel", "lut"},
        {"format", "exr|tiff|png|jpg", "image files", "exr"},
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
       {{"leds", "LIST", "LEDs", "W27,W40,W57,Red,Green,Blue"},
        {"intensities", "LIST", "drive levels in (0, 1]", "1,0.5,0.25"},
        {"alpha", "LED=A,...", "true relative LED intensities (default 1 each)", ""},
        {"gamma", "R,G,B", "the camera response DG = linear^gamma (with the response effect)",
         "1,1,1"},
        {"white-level", "V", "the exposure light's white green, as a fraction of full scale",
         "0.8"},
        {"exposure-light", "LIGHT", "the light that sets the exposure", "W57=1"},
        {"effects", "LIST", "sensor effects", "none"},
        {"size", "WxH", "image size in pixels", "480x320"},
        {"seed", "N", "noise seed", "1"},
        {"format", "exr|tiff|png|jpg", "image files", "exr"},
        kRig,
        kOut},
       0,
       0,
       runChartSeries,
       chartSeriesText});
  return out;
}

}  // namespace skin::cli
