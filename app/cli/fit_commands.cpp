// skinstudio isolate | fit | antera import | edit | reconstruct | compare
#include <chrono>
#include <iostream>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/fit/antera.h"
#include "core/fit/isolation.h"
#include "core/maps/maps_ops.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "core/workflows/antera_workflow.h"
#include "core/workflows/fit_workflow.h"
#include "core/workflows/inputs.h"
#include "core/workflows/maps_workflow.h"

namespace skin::cli {

const Option kConfig{"config", "FILE", "model configuration JSON (docs/model.md)", ""};

SkinModel modelOf(const Args& a) {
  return SkinModel(a.get("config") ? SkinModelConfig::load(*a.get("config")) : SkinModelConfig{});
}

// The LUT for a condition: --lut FILE (checked against the model), or the cached default.
Lut lutFor(const Args& a, const SkinModel& model, const RigProfile& rig,
           const std::string& condition, nlohmann::json& provenance) {
  CliJob job("LUT");
  workflows::LutWithSource lut = workflows::lutForCondition(
      a.get("lut"), model, rig, condition, job.ctx,
      [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; });
  provenance = lut.source;
  // lutForCondition made it non-const and holds the only reference: no copy of the table.
  return std::move(*std::const_pointer_cast<Lut>(lut.lut));
}

namespace {

const Option kOutput{"output", "FILE", "file to write", "", 'o'};

nlohmann::json statsJson(const FitStats& s, std::size_t pixels) {
  return {{"pixels", pixels},
          {"fitted", s.counts.fitted},
          {"masked",
           {{"total", s.counts.masked()},
            {"user", s.counts.userMasked},
            {"saturated", s.counts.saturated},
            {"black", s.counts.black},
            {"non_finite", s.counts.nonFinite},
            {"other_shot", s.counts.otherShot}}},
          {"negative_blue_clamped", s.negativeBlueClamped},
          {"outside_gamut", s.outsideGamut},
          {"search_fallbacks", s.searchFallbacks},
          {"residual_delta_e00",
           {{"median", s.residualMedian}, {"p95", s.residualP95}, {"max", s.residualMax}}},
          {"seconds", s.seconds}};
}

std::string statsText(const nlohmann::json& r) {
  std::ostringstream o;
  o << r.value("output", std::string()) << ": fitted " << r["fitted"] << " of " << r["pixels"]
    << " pixels (masked " << r["masked"]["total"] << "), residual dE00 median "
    << formatNumber(r["residual_delta_e00"]["median"].get<double>(), 3) << ", p95 "
    << formatNumber(r["residual_delta_e00"]["p95"].get<double>(), 3) << ", max "
    << formatNumber(r["residual_delta_e00"]["max"].get<double>(), 3) << ", "
    << formatNumber(r["seconds"].get<double>(), 3) << " s";
  if (r.value("outside_gamut", 0) > 0)
    o << "; " << r["outside_gamut"] << " outside the model's gamut (residual dE00 > "
      << formatNumber(FitStats::kOutsideGamutDeltaE) << ", see residual_dE)";
  if (r.contains("search_tree"))
    o << " (search tree "
      << (r["search_tree"]["source"] == "cache" ? "read from the cache" : "built") << " in "
      << formatNumber(r["search_tree"]["seconds"].get<double>(), 3) << " s)";
  o << "\n";
  // fit: what the shots were decoded with, and where each setting came from.
  if (r.contains("white_level") && r["white_level"].is_object()) {
    const nlohmann::json& rig = r["rig"];
    o << "decoded with white level " << formatNumber(r["white_level"]["value"].get<double>(), 6)
      << " (" << r["white_level"]["source"].get<std::string>() << "), input encoding "
      << r["input_encoding"]["value"].get<std::string>() << " ("
      << r["input_encoding"]["source"].get<std::string>() << "), rig '"
      << rig["value"]["name"].get<std::string>() << "' (" << rig["source"].get<std::string>()
      << ")\n";
  }
  return o.str();
}

PixelOptions pixelOptions(const Args& a) {
  PixelOptions p;
  p.encoding = parseInputEncoding(a.value("input-encoding"));
  p.whiteLevel = a.number("white-level");
  p.saturation = a.number("saturation");
  p.maskNonFinite = a.has("mask-nonfinite");
  return p;
}

nlohmann::json runIsolate(const Args& a) {
  a.requireSafeOutput({"broadband", "blue-mix", "rig"});
  const RigProfile rig = rigProfileOf(a);
  const Image bb = readImage(a.value("broadband")), mix = readImage(a.value("blue-mix"));
  const PixelOptions p = pixelOptions(a);
  // Linear values at the camera's scale; masked (saturated, black) pixels keep their raw values.
  auto linear = [&](const Image& img, const char* name) {
    return toLinearImage(decodeImage(img, p, rig.gamma, nullptr, name), p.whiteLevel, &img);
  };

  const IsolationResult r = isolateBlue(linear(bb, "broadband shot"),
                                        linear(mix, "broadband+blue shot"), rig.blueMixDelta);
  Image blue = r.blue;
  blue.attributes["skinstudio:metadata"] =
      nlohmann::json{
          {"format", "skinstudio-blue-isolation"},
          {"version", 1},
          {"delta", rig.blueMixDelta},
          {"rig_sha256", rig.hash()},
          {"inputs_sha256", workflows::hashedInputs({a.value("broadband"), a.value("blue-mix")})}}
          .dump();
  writeImage(a.value("output"), blue);
  return {{"output", a.value("output")},
          {"negative_clamped", r.negativeClamped},
          {"shift_px", {r.shiftX, r.shiftY}},
          {"delta", rig.blueMixDelta}};
}

std::vector<double> numbersOf(const Args& a, const std::string& option, std::size_t count);

nlohmann::json runFit(const Args& a) {
  a.requireSafeOutput({"broadband", "blue-mix", "mask", "lut", "model", "config", "rig"});
  workflows::FitPhotographsOptions w;
  FitOptions& o = w.fit;
  o.mode = parseFitMode(a.value("mode"));
  o.method = parseFitMethod(a.value("method"));
  o.search = parseSearchMethod(a.value("search"));
  o.pixels = pixelOptions(a);
  o.blueWeight = a.number("blue-weight");
  if (auto il = a.get("illuminant")) o.illuminant = *il;
  o.refineIterations =
      static_cast<int>(a.wholeNumber("iterations", 0, FitOptions::kMaxRefineIterations));
  o.interpolation = parseInterpolation(a.value("interpolation"));
  o.fallbackDistance = a.number("fallback-distance");
  o.spatial.enabled = a.has("spatial");
  o.spatial.radius =
      static_cast<int>(a.wholeNumber("spatial-radius", 1, SpatialOptions::kMaxRadius));
  o.spatial.rangeSigmas = a.number("spatial-sigmas");
  const std::vector<double> noise = numbersOf(a, "noise", 2);
  o.spatial.noise = {noise[0], noise[1]};
  o.check();  // before the command line's own checks, as before the workflow existed
  if (methodNeedsNetwork(o.method) && !a.get("model"))
    throw UsageError("--method nn needs --model F (skinstudio nn train)");
  if (!methodTakesNetwork(o.method) && a.get("model"))
    throw UsageError("--model is for --method nn or interp");
  if (o.mode == FitMode::Joint && !a.get("blue-mix"))
    throw UsageError("--mode joint needs --blue-mix (or use --mode broadband)");
  w.broadband = a.value("broadband");
  w.blueMix = a.get("blue-mix");
  w.mask = a.get("mask");
  w.network = a.get("model");
  w.rigFile = a.get("rig");
  w.config = a.get("config");
  w.lutFile = a.get("lut");
  w.output = a.value("output");
  w.log = [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; };
  // What the command line gives wins over the shots' metadata; what it leaves at its default
  // does not.
  w.chosen.whiteLevel = a.has("white-level");
  w.chosen.encoding = a.has("input-encoding");
  w.chosen.rig = a.has("rig");
  w.chosenSource = "command line";
  w.optionPrefix = "--";
  w.warn = [](const std::string& m) { std::cerr << "skinstudio: warning: " << m << "\n"; };
  CliJob job("fitting");
  const workflows::FitPhotographsResult r = workflows::fitPhotographs(w, job.ctx);
  nlohmann::json out = statsJson(r.stats, r.pixels);
  out["output"] = a.value("output");
  out["mode"] = a.value("mode");
  if (r.searchTree)
    out["search_tree"] = {{"seconds", r.searchSeconds},
                          {"source", r.searchTreeFromCache ? "cache" : "built"}};
  out["method"] = a.value("method");
  for (const char* key : {"white_level", "input_encoding", "rig"}) out[key] = r.settings[key];
  out["warnings"] = r.warnings;
  return out;
}

// An option's comma-separated numbers ("0,1", "X,Y,W,H"): a bad value is a usage error naming the
// option.
std::vector<double> numbersOf(const Args& a, const std::string& option, std::size_t count) {
  try {
    return parseNumberList(a.value(option), ',', count, "--" + option);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

nlohmann::json runAntera(const Args& a) {
  a.requireSafeOutput({"albedo", "pigmentation", "redness", "height", "config", "rig"});
  AnteraInputs in;
  if (auto d = a.get("dir")) in = findAnteraFiles(*d);
  if (auto f = a.get("albedo")) in.albedo = *f;
  if (auto f = a.get("pigmentation")) in.pigmentation.path = *f;
  if (auto f = a.get("redness")) in.redness.path = *f;
  if (auto f = a.get("height")) in.height = *f;
  if (in.albedo.empty() || in.pigmentation.path.empty() || in.redness.path.empty())
    throw UsageError("give --albedo, --pigmentation and --redness, or --dir D");
  requireNotAnInput(a.value("output"),
                    {in.albedo, in.pigmentation.path, in.redness.path, in.height.value_or("")},
                    "--output");
  for (auto [name, spec] :
       {std::pair{"pigmentation", &in.pigmentation}, {"redness", &in.redness}}) {
    spec->colormap = a.value(name + std::string("-colormap"));
    const std::vector<double> range = numbersOf(a, name + std::string("-range"), 2);
    spec->min = range[0];
    spec->max = range[1];
  }
  in.pitchMm = a.number("pitch");
  in.heightScale = a.number("height-scale");
  in.albedoEncoding = parseInputEncoding(a.value("albedo-encoding"));
  // X,Y,W,H in pixels, checked before the import.
  std::optional<std::array<int, 4>> region;
  if (a.get("region")) {
    const std::vector<double> v = numbersOf(a, "region", 4);
    region.emplace();
    for (std::size_t i = 0; i < 4; ++i)
      (*region)[i] = static_cast<int>(requireWholeNumber(v[i], -1e9, 1e9, "--region"));
  }
  workflows::AnteraImportOptions request;
  request.inputs = in;
  request.mode = parseAnteraMode(a.value("mode"));
  request.network = a.get("model");
  request.rigFile = a.get("rig");
  request.config = a.get("config");
  request.lutFile = a.get("lut");
  request.output = a.value("output");
  request.log = [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; };
  CliJob job("importing");
  const AnteraResult r = workflows::importAnteraExport(request, job.ctx).result;
  nlohmann::json out = statsJson(r.stats, static_cast<std::size_t>(r.maps.pixelCount()));
  out["output"] = a.value("output");
  out["mode"] = a.value("mode");
  out["pixel_pitch_mm"] = in.pitchMm;
  if (a.value("mode") == "augmented")
    out["remap"] = {{"cm", {{"scale", r.cm.scale}, {"offset", r.cm.offset}}},
                    {"ch", {{"scale", r.ch.scale}, {"offset", r.ch.offset}}}};
  if (region) {
    const int x = (*region)[0], y = (*region)[1], w = (*region)[2], h = (*region)[3];
    nlohmann::json stats = nlohmann::json::object();
    for (const char* ch : {"Cm", "Ch", "pigmentation", "redness"}) {
      if (!r.maps.channels.count(ch)) continue;
      const RegionStats s = regionStats(r.maps, ch, x, y, w, h);
      stats[ch] = {{"pixels", s.pixels},    {"average", s.mean},
                   {"variation", s.stddev}, {"relative_variation", s.relativeVariation},
                   {"min", s.min},          {"max", s.max}};
    }
    out["region"] = stats;
  }
  return out;
}

nlohmann::json runEdit(const Args& a) {
  a.requireSafeOutput({});
  workflows::EditMapsOptions request;
  request.input = a.positional()[0];
  request.output = a.value("output");
  request.strengths = {a.number("tan"), a.number("drain"), a.number("flush")};
  const EditStrengths& s = request.strengths;
  workflows::editMapBundle(request);
  return {{"output", request.output}, {"tan", s.tan}, {"drain", s.drain}, {"flush", s.flush}};
}

}  // namespace

SkinModelConfig bundleModelConfig(const MapBundle& maps, const std::string& path) {
  return workflows::bundleModelConfig(maps, path);
}

std::string writeLinearOrDisplay(const std::filesystem::path& out, Image img,
                                 nlohmann::json metadata) {
  std::string ext = out.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const bool linear = ext == ".exr";
  metadata["encoding"] = linear ? "linear-srgb" : "srgb";
  if (!linear && img.channels > 3) {
    Image rgb = img;
    rgb.channels = 3;
    rgb.channelNames = {"R", "G", "B"};
    rgb.pixels.resize(img.pixelCount() * 3);
    for (std::size_t p = 0; p < img.pixelCount(); ++p)
      for (int c = 0; c < 3; ++c) rgb.at(p, c) = img.at(p, c);
    img = std::move(rgb);
  }
  img.attributes["skinstudio:metadata"] = jsonText(metadata);
  if (linear)
    writeImage(out, img, PixelFormat::Float32);
  else if (ext == ".png" || ext == ".jpg" || ext == ".jpeg")
    writeImage(out, encodeForDisplay(img), PixelFormat::UInt8);
  else if (ext == ".tif" || ext == ".tiff")
    writeImage(out, encodeForDisplay(img), PixelFormat::UInt16);
  else
    fail(out.string(), ": unsupported output type (use .exr, .png, .jpg or .tif)");
  return metadata["encoding"];
}

namespace {

nlohmann::json runReconstruct(const Args& a) {
  a.requireSafeOutput({"rig"});
  workflows::ReconstructOptions request;
  request.mapsFile = a.positional()[0];
  request.light = a.value("illuminant");
  request.rigFile = a.get("rig");
  CliJob job("reconstructing");
  const workflows::Reconstruction r = workflows::reconstruct(request, job.ctx);
  const std::filesystem::path out = a.value("output");
  const std::string encoding = writeLinearOrDisplay(out, r.linear, r.metadata);
  return {{"output", out.string()}, {"light", r.light}, {"encoding", encoding}};
}

nlohmann::json runCompare(const Args& a) {
  workflows::CompareOptions request;
  request.a = a.positional()[0];
  request.b = a.positional()[1];
  if (auto e = a.get("encoding-a")) request.encodingA = parseInputEncoding(*e);
  if (auto e = a.get("encoding-b")) request.encodingB = parseInputEncoding(*e);
  request.mask = a.get("mask");
  request.deltaEOutput = a.get("map");
  const CompareStats s = workflows::compareFiles(request).stats;
  return {{"delta_e00", {{"median", s.median}, {"p95", s.p95}, {"max", s.max}, {"mean", s.mean}}},
          {"pixels", s.pixels}};
}

const std::vector<Option> kPixelOptions = {
    {"input-encoding", "linear|srgb|camera", "how the image values encode light (never guessed)",
     std::string(inputEncodingName(PixelOptions{}.encoding))},
    {"white-level", "V", "decoded value of the perfect white's green channel (positive)",
     formatNumber(PixelOptions{}.whiteLevel)},
    {"saturation", "V", "raw value at or above which a pixel counts as saturated (positive)",
     formatNumber(PixelOptions{}.saturation)},
    {"mask-nonfinite", "", "mask and count NaN or infinite pixels instead of failing", ""}};

// The rig's six LEDs, "W27, W40, …", as reconstruct's help names them.
std::string ledList() {
  std::string out;
  for (const char* led : kLedNames) out += (out.empty() ? "" : ", ") + std::string(led);
  return out;
}

// "MIN,MAX" of a default ScalarMapSpec.
std::string defaultRange() {
  return formatNumber(ScalarMapSpec{}.min) + "," + formatNumber(ScalarMapSpec{}.max);
}

std::vector<Option> join(std::vector<Option> a, const std::vector<Option>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

Command isolateCommand() {
  return {{"isolate"},
          "synthesise the blue-LED response from the broadband and broadband+blue shots (Eq. 1)",
          "",
          "blue = B - delta * A in linear camera RGB, delta from the rig profile; negative "
          "residuals are clamped and counted; shots of different sizes or misregistered by "
          "more than a pixel are an error.",
          join({{"broadband", "FILE", "the broadband (D65-metamer) shot", ""},
                {"blue-mix", "FILE", "the broadband+blue shot", ""},
                kRig,
                kOutput},
               kPixelOptions),
          0,
          0,
          runIsolate,
          {}};
}

Command fitCommand() {
  return {
      {"fit"},
      "estimate Cm, betam, Ch, Che per pixel by exact LUT search",
      "",
      "Modes: joint (CIELAB under the broadband light + weighted isolated blue, the "
      "paper's protocol), broadband (CIELAB only), 2d (fixed betam and Che). With "
      "--illuminant the image is an albedo or photograph whose display-sRGB colours are "
      "taken as CIELAB under that light (broadband and 2d modes). Without --lut the cached "
      "LUT for the condition is built or reused.",
      join({{"broadband", "FILE", "broadband shot, photograph or albedo map", ""},
            {"blue-mix", "FILE", "broadband+blue shot (joint mode)", ""},
            {"mask", "FILE", "pixels below 0.5 are not fitted", ""},
            {"mode", "joint|broadband|2d", "what is searched",
             std::string(fitModeName(FitOptions{}.mode))},
            {"method", std::string(kFitMethodNames),
             "LUT hit, LUT hit refined on the spectral model, the neural cascade, or a start "
             "(the cascade's with --model, else the LUT hit) refined on the interpolated LUT",
             std::string(fitMethodName(FitOptions{}.method))},
            {"model", "FILE",
             "the trained cascade for --method nn, or interp's start (skinstudio nn train)", ""},
            {"iterations", "N", "lut-refine's and interp's iteration bound",
             std::to_string(FitOptions{}.refineIterations)},
            {"interpolation", "linear|cubic", "interp's model of the LUT between its entries",
             std::string(interpolationName(FitOptions{}.interpolation))},
            {"fallback-distance", "D",
             "interp from --model: pixels left further than D (CIELAB units) from their colour "
             "are searched and refined again",
             formatNumber(FitOptions{}.fallbackDistance)},
            {"spatial", "", "smooth the shots by the camera's noise model before fitting", ""},
            {"spatial-radius", "R", "taps each side, along rows then columns",
             std::to_string(SpatialOptions{}.radius)},
            {"spatial-sigmas", "K", "how many noise sigmas of difference still average",
             formatNumber(SpatialOptions{}.rangeSigmas)},
            {"noise", "A,B", "the camera's noise: variance a*mu + b relative to the white",
             formatNumber(NoiseModel{}.a, 10) + "," + formatNumber(NoiseModel{}.b, 10)},
            {"search", "kdtree|brute", "exact nearest-neighbour search",
             FitOptions{}.search == SearchMethod::KdTree ? "kdtree" : "brute"},
            {"blue-weight", "W", "weight of the blue albedo against CIELAB units (0.001 to 1e6)",
             formatNumber(FitOptions{}.blueWeight)},
            {"illuminant", "NAME|FILE", "fit an albedo under this light", ""},
            {"lut", "FILE", "LUT file (default: the cached LUT for the condition)", ""},
            kRig,
            kConfig,
            kOutput},
           kPixelOptions),
      0,
      0,
      runFit,
      statsText};
}

Command anteraCommand() {
  return {
      {"antera", "import"},
      "import an Antera 3D export and remap it to the model (paper 5.1)",
      "",
      "Maps are grayscale (value = min + gray * (max - min)) or false colour inverted "
      "through --*-colormap (jet, or a CSV index,r,g,b) over --*-range.",
      {{"dir", "DIR", "export folder (files named *albedo*, *pigment*, *redness*, *height*)", ""},
       {"albedo", "FILE", "albedo image", ""},
       {"pigmentation", "FILE", "pigmentation (melanin) map", ""},
       {"redness", "FILE", "redness (haemoglobin) map", ""},
       {"height", "FILE", "height map image", ""},
       {"height-scale", "MM", "millimetres per height-map unit",
        formatNumber(AnteraInputs{}.heightScale)},
       {"pitch", "MM", "pixel pitch", formatNumber(AnteraInputs{}.pitchMm)},
       {"pigmentation-colormap", "gray|jet|FILE", "how the pigmentation map encodes values",
        ScalarMapSpec{}.colormap},
       {"pigmentation-range", "MIN,MAX", "value range of the pigmentation map", defaultRange()},
       {"redness-colormap", "gray|jet|FILE", "how the redness map encodes values",
        ScalarMapSpec{}.colormap},
       {"redness-range", "MIN,MAX", "value range of the redness map", defaultRange()},
       {"albedo-encoding", "srgb|linear", "albedo pixel encoding",
        std::string(inputEncodingName(AnteraInputs{}.albedoEncoding))},
       {"mode", "augmented|albedo-only", "remap with the device maps, or fit the albedo alone",
        std::string(anteraModeName(workflows::AnteraImportOptions{}.mode))},
       {"region", "X,Y,W,H", "Antera-style region statistics for this rectangle", ""},
       {"lut", "FILE", "LUT under the Antera illuminant", ""},
       {"model", "FILE", "an antera cascade (nn train --input antera) for betam and Che", ""},
       kRig,
       kConfig,
       kOutput},
      0,
      0,
      runAntera,
      statsText};
}

Command editCommand() {
  return {
      {"edit"},
      "physiological edits of parameter maps: tan, drain, flush (paper 7)",
      "MAPS",
      "Strength 0 = none, 1 = the paper's edit, continuous beyond; clamped to the model "
      "range. The input is never overwritten.",
      {{"tan", "S", "melanin: cube root x1.1 + 0.08 at S = 1", formatNumber(EditStrengths{}.tan)},
       {"drain", "S", "haemoglobin: cube root / 1.5 at S = 1", formatNumber(EditStrengths{}.drain)},
       {"flush", "S", "haemoglobin x 1.1 at S = 1", formatNumber(EditStrengths{}.flush)},
       kOutput},
      1,
      1,
      runEdit,
      {}};
}

Command reconstructCommand() {
  return {{"reconstruct"},
          "render parameter maps as the albedo under a light",
          "MAPS",
          "Lights: " + ledList() +
              ", d65-metamer (the rig), or any illuminant "
              "name or file. EXR output is linear sRGB (float); PNG/JPEG display sRGB 8-bit; TIFF "
              "display sRGB 16-bit; D65-referred (the light's white adapted to D65).",
          {{"illuminant", "NAME|FILE", "light to reconstruct under", ""}, kRig, kOutput},
          1,
          1,
          runReconstruct,
          {}};
}

Command compareCommand() {
  return {{"compare"},
          "CIEDE2000 difference of two images over a mask",
          "A B",
          "Encodings default to linear for EXR and sRGB for other files; both are taken as "
          "D65-referred sRGB.",
          {{"mask", "FILE", "pixels below 0.5 are excluded", ""},
           {"encoding-a", "linear|srgb", "encoding of A", ""},
           {"encoding-b", "linear|srgb", "encoding of B", ""},
           {"map", "FILE", "write the per-pixel dE00 map (EXR)", ""}},
          2,
          2,
          runCompare,
          [](const nlohmann::json& r) {
            return "dE00 median " + formatNumber(r["delta_e00"]["median"].get<double>(), 4) +
                   ", p95 " + formatNumber(r["delta_e00"]["p95"].get<double>(), 4) + ", max " +
                   formatNumber(r["delta_e00"]["max"].get<double>(), 4) + "\n";
          }};
}

}  // namespace

std::vector<Command> fitCommands() {
  return {isolateCommand(), fitCommand(),         anteraCommand(),
          editCommand(),    reconstructCommand(), compareCommand()};
}

}  // namespace skin::cli
