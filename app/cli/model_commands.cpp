// skinstudio model spectrum | color | diffusion | profile | gamut, and lut build | info
#include <iostream>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/color/camera.h"
#include "core/color/cat.h"
#include "core/lut/gamut.h"
#include "core/lut/lut.h"
#include "core/util/error.h"

namespace skin::cli {
namespace {

const std::vector<Option> kParameterOptions = {
    {"cm", "X", "melanin volume fraction Cm (0.002-0.5)", ""},
    {"betam", "X", "eumelanin share of the melanin (0-1)", ""},
    {"ch", "X", "dermal haemoglobin fraction Ch (0.003-0.32)", ""},
    {"che", "X", "epidermal haemoglobin as a fraction of Ch (0-0.6)", ""},
    {"config", "FILE", "model configuration JSON (docs/model.md)", ""},
    {"clamp", "", "clamp parameters into the model range instead of rejecting them", ""},
    {"grid", "START:END:STEP", "working wavelength grid in nm", "380:780:5"}};

std::vector<Option> withParameters(std::vector<Option> extra) {
  std::vector<Option> all = kParameterOptions;
  all.insert(all.end(), extra.begin(), extra.end());
  return all;
}

SkinModel modelFrom(const Args& args) {
  const SkinModelConfig config =
      args.get("config") ? SkinModelConfig::load(*args.get("config")) : SkinModelConfig{};
  const WavelengthGrid grid = WavelengthGrid::parse(args.value("grid"));
  try {
    return SkinModel(config, grid);
  } catch (const Error& e) {
    // The spectra are only known on the grid: a constant that overflows there names the file.
    if (args.get("config")) fail(*args.get("config"), ": ", e.what());
    throw;
  }
}

SkinParameters parametersFrom(const Args& args, const SkinModel& model) {
  const SkinParameters p{args.number("cm"), args.number("betam"), args.number("ch"),
                         args.number("che")};
  return model.checkParameters(p, args.has("clamp") ? RangePolicy::Clamp : RangePolicy::Reject);
}

nlohmann::json parametersJson(const SkinParameters& p) {
  return {{"cm", p.cm},
          {"betam", p.betam},
          {"ch", p.ch},
          {"che", p.che},
          {"che_total", p.cheAbsolute()}};
}

nlohmann::json runSpectrum(const Args& args) {
  const SkinModel model = modelFrom(args);
  const SkinParameters p = parametersFrom(args, model);
  ModelDiagnostics diag;
  const auto r = model.reflectance(p, &diag);
  return {{"wavelength_nm", model.grid().wavelengths()},
          {"reflectance", r},
          {"parameters", parametersJson(p)},
          {"model_config_sha256", model.config().hash()},
          {"diagnostics",
           {{"thin_slab_clamps", diag.thinSlabClamps}, {"max_pole_pairs", diag.maxPolePairs}}}};
}

nlohmann::json runColor(const Args& args) {
  const SkinModel model = modelFrom(args);
  const SkinParameters p = parametersFrom(args, model);
  const WavelengthGrid& grid = model.grid();
  if (args.get("illuminant").has_value() == args.get("led-mix").has_value())
    throw UsageError("give exactly one of --illuminant and --led-mix");
  const Spectrum illuminant =
      args.get("led-mix")
          ? rigProfileOf(args).mixSpectrum(parseLedWeights(args.value("led-mix")), grid)
          : loadIlluminant(args.value("illuminant"), grid);
  const Colorimeter colorimeter(loadObserver(args.value("observer"), grid), illuminant);
  const auto r = model.reflectance(p);
  const Vec3 xyz = colorimeter.xyz(r);
  const Vec3 lab = xyzToLab(xyz, colorimeter.white());
  const Mat3 toD65 = adaptationMatrix(parseCatMethod(args.value("cat")),
                                      colorimeter.white() / 100.0, linearSrgbToXyz(Vec3::Ones()));
  const Vec3 srgb = srgbEncode(xyzToLinearSrgb(toD65 * xyz / 100.0));
  nlohmann::json out = {
      {"xyz", vec3Json(xyz[0], xyz[1], xyz[2])},
      {"lab", vec3Json(lab[0], lab[1], lab[2])},
      {"srgb", vec3Json(srgb[0], srgb[1], srgb[2])},
      {"white", vec3Json(colorimeter.white()[0], colorimeter.white()[1], colorimeter.white()[2])},
      {"parameters", parametersJson(p)}};
  if (auto cam = args.get("camera")) {
    const Vec3 rgb = CameraSensor(CameraModel::load(*cam, grid), illuminant).rgb(r);
    out["camera_rgb"] = vec3Json(rgb[0], rgb[1], rgb[2]);
  }
  return out;
}

PoleOptions polesFrom(const Args& args) {
  const std::string s = args.value("poles");
  PoleOptions p;
  if (s == "auto" || s == "infinite")
    p.mode = PoleMode::Infinite;
  else if (s == "adaptive")
    p.mode = PoleMode::Adaptive;
  else {
    // Bounded like diffusion.poles in a configuration: 2e9 pairs would hang.
    p.mode = PoleMode::Fixed;
    p.pairs = static_cast<int>(args.wholeNumber("poles", 0, kMaxPolePairs));
  }
  return p;
}

// A relative index where the diffuse-Fresnel fit holds (η = 10 gave R = 3226).
double etaOption(const Args& args, const std::string& name) {
  const double eta = args.number(name);
  try {
    requireFresnelFitRange(eta, "--" + name);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  return eta;
}

nlohmann::json runDiffusion(const Args& args) {
  const Medium m{args.number("sigma-a"), args.number("sigma-s-prime")};
  const double etaTop = etaOption(args, "eta-top");
  const double etaBottom = args.get("eta-bottom") ? etaOption(args, "eta-bottom") : etaTop;
  if (!args.get("thickness")) {
    const double r = dipoleTotal(m, boundaryA(etaTop));
    return {{"R_total", r}, {"T_total", 0.0}, {"model", "dipole"}, {"A_top", boundaryA(etaTop)}};
  }
  SlabDiagnostics diag;
  const SlabTotals t = multipoleTotals(m, args.number("thickness"), boundaryA(etaTop),
                                       boundaryA(etaBottom), polesFrom(args), &diag);
  nlohmann::json out = {{"R_total", t.R},
                        {"T_total", t.T},
                        {"model", "multipole"},
                        {"A_top", boundaryA(etaTop)},
                        {"A_bottom", boundaryA(etaBottom)},
                        {"thin_slab_clamped", diag.thinSlabClamped}};
  out["pole_pairs"] = diag.pairs < 0 ? nlohmann::json("infinite") : nlohmann::json(diag.pairs);
  return out;
}

nlohmann::json runProfile(const Args& args) {
  const SkinModel model = modelFrom(args);
  const SkinParameters p = parametersFrom(args, model);
  const double rMax = args.number("r-max");
  if (!(rMax > 0 && rMax <= SkinModel::kMaxProfileRadiusMm))
    throw UsageError("--r-max: expected a radius in (0, " +
                     formatNumber(SkinModel::kMaxProfileRadiusMm) + "] mm, got " +
                     formatNumber(rMax));
  // Whole numbers in range before any cast: 16.9 is not 16, 3e9 is not -2147483648.
  const auto samples = static_cast<std::size_t>(args.wholeNumber("samples", 2, 100000));
  SkinModel::ProfileQuadrature quad;
  quad.qSamples = static_cast<int>(args.wholeNumber("q-samples", SkinModel::kMinProfileQSamples,
                                                    SkinModel::kMaxProfileQSamples));
  std::vector<double> r(samples);
  // The fraction first: rMax · k would overflow before the division for rMax near DBL_MAX.
  for (std::size_t k = 0; k < r.size(); ++k)
    r[k] = rMax * (static_cast<double>(k) / static_cast<double>(samples - 1));
  const WavelengthGrid& g = model.grid();
  nlohmann::json out = {{"r_mm", r}, {"parameters", parametersJson(p)}};
  if (args.get("wavelength") && args.get("illuminant"))
    throw UsageError("give --wavelength or --illuminant, not both");
  if (auto wl = args.get("wavelength")) {
    const double nm = args.number("wavelength");
    const double k = (nm - g.start) / g.step;
    if (k < 0 || k > static_cast<double>(g.size() - 1) || std::abs(k - std::round(k)) > 1e-9)
      fail("--wavelength ", nm, " nm is not on the grid ", g.toString());
    out["wavelength_nm"] = nm;
    out["R"] = model.profile(p, static_cast<std::size_t>(std::lround(k)), r, quad);
    out["units"] = "mm^-2";
    return out;
  }
  // Linear sRGB (D65-referred) profiles under the illuminant: XYZ weights on the Y = 1 scale,
  // adapted to D65 with --cat, through the sRGB matrix; each integrates to the albedo's colour.
  const Spectrum illuminant = loadIlluminant(args.value("illuminant"), g);
  const Colorimeter colorimeter(loadObserver("2", g), illuminant, 1.0);
  Mat3 srgbMatrix;
  for (int c = 0; c < 3; ++c) srgbMatrix.col(c) = xyzToLinearSrgb(Vec3::Unit(c));
  const Mat3 m = srgbMatrix * adaptationMatrix(parseCatMethod(args.value("cat")),
                                               colorimeter.white(), linearSrgbToXyz(Vec3::Ones()));
  const Eigen::MatrixXd weights = m * colorimeter.weights();
  const auto rgb = model.weightedProfile(p, weights, r, quad);
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t k = 0; k < r.size(); ++k)
    rows.push_back(vec3Json(rgb[0][k], rgb[1][k], rgb[2][k]));
  out["R"] = rows;
  out["illuminant"] = illuminant.name;
  out["units"] = "linear sRGB per mm^2";
  return out;
}

nlohmann::json runGamut(const Args& args) {
  const SkinModel model = modelFrom(args);
  const Spectrum illuminant = loadIlluminant(args.value("illuminant"), model.grid());
  const auto references = loadReferenceColours(args.value("reference"), illuminant);
  CliJob job("gamut");
  const GamutReport report =
      modelGamut(model, illuminant, references, job.ctx, {48, 10, 48, 4}, args.number("threshold"));
  nlohmann::json matches = nlohmann::json::array();
  for (const auto& m : report.matches)
    matches.push_back(
        {{"name", m.reference.name},
         {"reference_lab", vec3Json(m.reference.lab[0], m.reference.lab[1], m.reference.lab[2])},
         {"model_lab", vec3Json(m.modelLab[0], m.modelLab[1], m.modelLab[2])},
         {"parameters", parametersJson(m.parameters)},
         {"delta_e00", m.deltaE00}});
  return {{"matches", matches},
          {"coverage", report.coverage},
          {"threshold_delta_e00", report.threshold},
          {"illuminant", illuminant.name},
          {"combination", std::string(layerCombinationName(model.config().combination))},
          {"model_config_sha256", model.config().hash()}};
}

std::string gamutText(const nlohmann::json& r) {
  std::ostringstream out;
  for (const auto& m : r["matches"])
    out << m["name"].get<std::string>() << ": dE00 "
        << formatNumber(m["delta_e00"].get<double>(), 3) << " (model Lab "
        << formatNumber(m["model_lab"][0].get<double>(), 4) << " "
        << formatNumber(m["model_lab"][1].get<double>(), 3) << " "
        << formatNumber(m["model_lab"][2].get<double>(), 3) << ")\n";
  out << "coverage (dE00 <= " << r["threshold_delta_e00"].get<double>()
      << "): " << formatNumber(100 * r["coverage"].get<double>(), 3) << " %\n";
  return out.str();
}

nlohmann::json runLutBuild(const Args& args) {
  args.requireSafeOutput({"config", "rig"});
  const SkinModel model = modelFrom(args);
  const RigProfile rig = rigProfileOf(args);
  LutBuildOptions options;
  try {
    options.bins = LutAxes::parseBins(args.value("bins"));
  } catch (const Error& e) {
    throw UsageError(std::string("--bins: ") + e.what());
  }
  options.spectra = args.has("spectra");
  const LutCondition condition = makeLutCondition(args.value("condition"), rig, model.grid());
  CliJob job;
  const JobContext& ctx = job.ctx;
  if (args.get("output").has_value() == args.has("cache"))
    throw UsageError("give exactly one of -o FILE and --cache");
  const auto t0 = std::chrono::steady_clock::now();
  std::filesystem::path file;
  Lut lut;
  if (args.has("cache")) {
    lut = cachedLut(
        model, condition, options, ctx,
        [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; }, &file);
  } else {
    lut = buildLut(model, condition, options, ctx);
    file = args.value("output");
    lut.save(file);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json info = lut.info();
  info.erase("axes");
  info["file"] = file.string();
  info["seconds"] = seconds;
  return info;
}

nlohmann::json runLutInfo(const Args& args) {
  nlohmann::json info = Lut::load(args.positional()[0]).info();
  if (!args.has("axes")) info.erase("axes");
  info["file"] = args.positional()[0];
  return info;
}

std::string lutText(const nlohmann::json& r) {
  std::ostringstream out;
  out << r["file"].get<std::string>() << ": condition " << r["condition"].get<std::string>()
      << ", bins " << r["bins"].dump() << " (" << r["entries"] << " entries), features "
      << r["features"].dump() << ", "
      << formatNumber(r["payload_bytes"].get<double>() / 1048576.0, 4) << " MiB";
  if (r.contains("seconds"))
    out << ", built in " << formatNumber(r["seconds"].get<double>(), 3) << " s";
  out << "\n  model config " << r["hashes"]["model_config"].get<std::string>() << "\n";
  return out.str();
}

// "256,10,256,4": LutBuildOptions' bins, as --bins takes them.
std::string defaultBins() {
  std::string out;
  for (int b : LutBuildOptions{}.bins) out += (out.empty() ? "" : ",") + std::to_string(b);
  return out;
}

}  // namespace

std::vector<Command> modelCommands() {
  const std::string kBins = defaultBins();  // --help shows LutBuildOptions' own
  std::vector<Command> out;
  out.push_back({{"model", "spectrum"},
                 "spectral reflectance of the skin model for one parameter set",
                 "",
                 "The two-layer model of docs/model.md evaluated exactly (closed-form multipole) "
                 "at every grid wavelength.",
                 kParameterOptions,
                 0,
                 0,
                 runSpectrum,
                 [](const nlohmann::json& r) {
                   std::ostringstream s;
                   for (std::size_t i = 0; i < r["wavelength_nm"].size(); ++i)
                     s << r["wavelength_nm"][i].get<double>() << " "
                       << formatNumber(r["reflectance"][i].get<double>(), 6) << "\n";
                   return s.str();
                 }});
  out.push_back(
      {{"model", "color"},
       "colour of the skin model under an illuminant (XYZ, Lab, sRGB, camera RGB)",
       "",
       "XYZ on the Y = 100 scale, Lab against the illuminant's white, sRGB after adapting "
       "that white to D65 with --cat.",
       withParameters({{"illuminant", "NAME|FILE", "illuminant", ""},
                       {"led-mix", "LED=W,...", "the rig's LEDs mixed, e.g. W57=1,Blue=0.5", ""},
                       {"rig", "FILE", "rig profile for --led-mix (default: the shipped one)", ""},
                       {"observer", "2|10|FILE", "standard observer", "2"},
                       {"camera", "NAME|FILE", "camera sensitivities", ""},
                       {"cat", "NAME", "adaptation to D65 for sRGB", "bianco-2010"}}),
       0,
       0,
       runColor,
       [](const nlohmann::json& r) {
         return "Lab " + formatNumber(r["lab"][0].get<double>(), 5) + " " +
                formatNumber(r["lab"][1].get<double>(), 4) + " " +
                formatNumber(r["lab"][2].get<double>(), 4) + "\n";
       }});
  out.push_back({{"model", "diffusion"},
                 "total diffuse reflectance and transmittance of one layer (dipole or multipole)",
                 "",
                 "Without --thickness: the semi-infinite dipole (Jensen 2001). With it: the "
                 "multipole slab (Donner & Jensen 2005) lit through the top face. --eta-* are the "
                 "relative indices (layer over outside) at each face.",
                 {{"sigma-a", "MM^-1", "absorption coefficient", ""},
                  {"sigma-s-prime", "MM^-1", "reduced scattering coefficient", ""},
                  {"thickness", "MM", "slab thickness (omit for a half-space)", ""},
                  {"eta-top", "E", "relative index at the lit face", "1.4"},
                  {"eta-bottom", "E", "relative index at the far face (default: eta-top)", ""},
                  {"poles", "auto|adaptive|N",
                   "multipole series: closed form, adaptive sum, or N pairs", "auto"}},
                 0,
                 0,
                 runDiffusion,
                 [](const nlohmann::json& r) {
                   return "R_total " + formatNumber(r["R_total"].get<double>(), 8) + "  T_total " +
                          formatNumber(r["T_total"].get<double>(), 8) + "\n";
                 }});
  out.push_back(
      {{"model", "profile"},
       "radial diffuse reflectance profile R(r) of the two-layer model",
       "",
       "Per wavelength (mm^-2) or as linear sRGB under an illuminant; the Hankel-domain "
       "product of the layers' transforms, inverted by the trapezoid rule.",
       withParameters({{"r-max", "MM", "largest radius", ""},
                       {"samples", "N", "radii from 0 to r-max", ""},
                       {"wavelength", "NM", "one grid wavelength", ""},
                       {"illuminant", "NAME|FILE", "linear sRGB profiles under this light", ""},
                       {"q-samples", "N", "Hankel quadrature steps",
                        formatNumber(SkinModel::ProfileQuadrature{}.qSamples)},
                       {"cat", "NAME", "adaptation to D65 for the RGB profiles", "bianco-2010"}}),
       0,
       0,
       runProfile,
       {}});
  out.push_back({{"model", "gamut"},
                 "nearest model colours to reference colours, and the share within dE00 <= 2",
                 "",
                 "References: a reflectance table (e.g. colorchecker-ohta:light_skin) seen under "
                 "--illuminant, or a CSV with columns L,a,b. Exhaustive search over a 48x10x48x4 "
                 "LUT, then a bounded pattern search on the model.",
                 {{"illuminant", "NAME|FILE", "illuminant", ""},
                  {"reference", "NAME|FILE", "reference colours", ""},
                  {"threshold", "DE", "coverage threshold", "2"},
                  {"config", "FILE", "model configuration JSON", ""},
                  {"grid", "START:END:STEP", "working wavelength grid in nm", "380:780:5"}},
                 0,
                 0,
                 runGamut,
                 gamutText});
  out.push_back({{"lut", "build"},
                 "build a 4D look-up table of model colours for a measurement condition",
                 "",
                 "Conditions: led-sphere (CIELAB under the rig's broadband light + camera blue "
                 "albedo under the blue LED), antera (CIELAB under the rig's Antera illuminant), "
                 "or an illuminant name or file (CIELAB under it).",
                 {{"condition", "led-sphere|antera|ILLUMINANT", "measurement condition", ""},
                  kRig,
                  {"bins", "CM,BETAM,CH,CHE", "bins per axis", kBins},
                  {"spectra", "", "also store the full spectrum of every entry", ""},
                  {"config", "FILE", "model configuration JSON", ""},
                  {"grid", "START:END:STEP", "working wavelength grid in nm", "380:780:5"},
                  {"output", "FILE", "LUT file to write", "", 'o'},
                  {"cache", "", "build into (or reuse from) the user LUT cache instead of -o", ""}},
                 0,
                 0,
                 runLutBuild,
                 lutText});
  out.push_back({{"lut", "info"},
                 "describe a LUT file: axes, condition, hashes, size",
                 "FILE",
                 "",
                 {{"axes", "", "include every axis value", ""}},
                 1,
                 1,
                 runLutInfo,
                 lutText});
  return out;
}

}  // namespace skin::cli
