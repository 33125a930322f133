// skinstudio spectrum list | info | color
#include <sstream>

#include "app/cli/command.h"
#include "core/color/camera.h"
#include "core/color/cat.h"
#include "core/color/cct.h"
#include "core/color/colorimetry.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin::cli {
namespace {

const Option kGridOption{"grid", "START:END:STEP", "working wavelength grid in nm", "380:780:5"};
const Option kOutsideOption{"outside", "zero|clamp|error",
                            "what a user file's values are outside its range", "error"};

nlohmann::json runList(const Args&) {
  nlohmann::json items = nlohmann::json::array();
  for (const auto& b : builtinSpectra()) {
    nlohmann::json cols = nlohmann::json::array();
    for (auto c : b.columns) cols.push_back(std::string(c));
    items.push_back({{"name", std::string(b.name)},
                     {"kind", std::string(spectralKindName(b.kind))},
                     {"columns", cols},
                     {"description", std::string(b.description)}});
  }
  return {{"spectra", items}};
}

nlohmann::json runInfo(const Args& args) {
  const std::string spec = args.positional()[0];
  const LoadedSpectral loaded = loadSpectral(spec, parseOutsideRange(args.value("outside")));
  const SpectralTable& t = loaded.table;
  nlohmann::json out = {
      {"name", spec},
      {"source", loaded.builtin ? std::string(loaded.builtin->resource) : t.source},
      {"kind", loaded.builtin ? std::string(spectralKindName(loaded.builtin->kind))
                              : std::string(args.has("emitter") ? "illuminant" : "file")},
      {"sha256", loaded.sha256},
      {"rows", t.rows()},
      {"range_nm", {t.wavelengths.front(), t.wavelengths.back()}},
      {"columns", t.columns},
      {"outside_range", std::string(outsideRangeName(t.outside))}};
  double step = 0;
  out["step_nm"] = t.isRegular(&step) ? nlohmann::json(step) : nlohmann::json(nullptr);
  if (loaded.builtin) out["attribution"] = std::string(loaded.builtin->attribution);
  const bool emitter =
      (loaded.builtin && loaded.builtin->kind == SpectralKind::Illuminant) || args.has("emitter");
  if (emitter) {
    const WavelengthGrid grid = WavelengthGrid::parse(args.value("grid"));
    const Observer observer = loadObserver("2", grid);
    nlohmann::json emitters = nlohmann::json::array();
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      for (double v : t.values[c])
        if (v < 0)
          fail(t.source, ": column '", t.columns[c], "' has negative power; not an emitter");
      const Spectrum s = resampleColumn(t, c, grid);
      const CctResult cct = cctOfEmitter(s, observer);
      const Vec3 xyz = emitterXyz(observer, s);
      emitters.push_back({{"column", t.columns[c]},
                          {"cct_K", cct.cctKelvin},
                          {"duv", cct.duv},
                          {"xy", {xyz[0] / xyz.sum(), xyz[1] / xyz.sum()}}});
    }
    out["emitters"] = emitters;
    out["grid"] = grid.toString();
  }
  return out;
}

std::string infoText(const nlohmann::json& r) {
  std::ostringstream out;
  out << r["name"].get<std::string>() << " (" << r["kind"].get<std::string>() << ")\n"
      << "  source:  " << r["source"].get<std::string>() << "\n"
      << "  sha256:  " << r["sha256"].get<std::string>() << "\n"
      << "  range:   " << r["range_nm"][0] << "-" << r["range_nm"][1] << " nm, " << r["rows"]
      << " rows, step "
      << (r["step_nm"].is_null() ? std::string("irregular")
                                 : formatNumber(r["step_nm"].get<double>()) + " nm")
      << "\n  outside: " << r["outside_range"].get<std::string>() << "\n  columns:";
  for (const auto& c : r["columns"]) out << " " << c.get<std::string>();
  out << "\n";
  if (r.contains("emitters"))
    for (const auto& e : r["emitters"])
      out << "  " << e["column"].get<std::string>() << ": CCT "
          << formatNumber(e["cct_K"].get<double>(), 5) << " K, Duv "
          << formatNumber(e["duv"].get<double>(), 3) << "\n";
  if (r.contains("attribution"))
    out << "  data:    " << r["attribution"].get<std::string>() << "\n";
  return out.str();
}

nlohmann::json runColor(const Args& args) {
  const WavelengthGrid grid = WavelengthGrid::parse(args.value("grid"));
  const OutsideRange outside = parseOutsideRange(args.value("outside"));
  const Observer observer = loadObserver(args.value("observer"), grid);
  const Spectrum illuminant = loadIlluminant(args.value("illuminant"), grid, outside);
  const LoadedSpectral refl = loadSpectral(args.value("reflectance"), outside);
  const CatMethod cat = parseCatMethod(args.value("cat"));
  const Colorimeter colorimeter(observer, illuminant);
  const Vec3 white = colorimeter.white();
  std::optional<CameraSensor> sensor;
  if (auto cam = args.get("camera")) sensor.emplace(CameraModel::load(*cam, grid), illuminant);
  // For display, XYZ under the illuminant is adapted to the sRGB white (D65) with --cat.
  const Vec3 srgbWhite = linearSrgbToXyz(Vec3::Ones());
  const Mat3 toD65 = adaptationMatrix(cat, white / 100.0, srgbWhite);

  nlohmann::json samples = nlohmann::json::array();
  for (std::size_t c = 0; c < refl.table.columns.size(); ++c) {
    const Spectrum r = resampleColumn(refl.table, c, grid);
    const Vec3 xyz = colorimeter.xyz(r.values);
    const Vec3 lab = xyzToLab(xyz, white);
    const Vec3 srgb = srgbEncode(xyzToLinearSrgb(toD65 * (xyz / 100.0)));
    nlohmann::json s = {{"name", refl.table.columns[c]},
                        {"xyz", vec3Json(xyz[0], xyz[1], xyz[2])},
                        {"lab", vec3Json(lab[0], lab[1], lab[2])},
                        {"srgb", vec3Json(srgb[0], srgb[1], srgb[2])}};
    if (sensor) {
      const Vec3 rgb = sensor->rgb(r.values);
      s["camera_rgb"] = vec3Json(rgb[0], rgb[1], rgb[2]);
    }
    samples.push_back(s);
  }
  return {{"samples", samples},
          {"white", vec3Json(white[0], white[1], white[2])},
          {"illuminant", illuminant.name},
          {"observer", observer.name},
          {"grid", grid.toString()},
          {"cat", std::string(catName(cat))},
          {"reflectance_sha256", refl.sha256}};
}

std::string colorText(const nlohmann::json& r) {
  std::ostringstream out;
  out << "illuminant " << r["illuminant"].get<std::string>() << ", observer "
      << r["observer"].get<std::string>() << ", grid " << r["grid"].get<std::string>() << "\n";
  out.setf(std::ios::fixed);
  out.precision(3);
  for (const auto& s : r["samples"]) {
    out << "  " << s["name"].get<std::string>() << ": Lab";
    for (const auto& v : s["lab"]) out << " " << v.get<double>();
    out << "  XYZ";
    for (const auto& v : s["xyz"]) out << " " << v.get<double>();
    if (s.contains("camera_rgb")) {
      out << "  camera";
      for (const auto& v : s["camera_rgb"]) out << " " << v.get<double>();
    }
    out << "\n";
  }
  return out.str();
}

}  // namespace

std::vector<Command> spectrumCommands() {
  std::vector<Command> out;
  out.push_back({{"spectrum", "list"},
                 "list the builtin spectral tables",
                 "",
                 "",
                 {},
                 0,
                 0,
                 runList,
                 [](const nlohmann::json& r) {
                   std::string s;
                   for (const auto& i : r["spectra"])
                     s += i["name"].get<std::string>() + "  (" + i["kind"].get<std::string>() +
                          ") " + i["description"].get<std::string>() + "\n";
                   return s;
                 }});
  out.push_back(
      {{"spectrum", "info"},
       "describe a builtin table or spectral file (range, step, columns, CCT/Duv of emitters)",
       "NAME|FILE[:column]",
       "Files are CSV (wavelength_nm,<columns>) or CGATS (.sp/.cmf as Argyll and colord "
       "write them).",
       {kGridOption,
        kOutsideOption,
        {"emitter", "", "treat a file as an emitter and report CCT/Duv", ""}},
       1,
       1,
       runInfo,
       infoText});
  out.push_back(
      {{"spectrum", "color"},
       "colour of reflectance spectra under an illuminant (XYZ, Lab, sRGB, camera RGB)",
       "",
       "One sample per reflectance column. XYZ on the Y = 100 scale (perfect reflector), "
       "Lab against the illuminant's white, sRGB after adapting that white to D65 with "
       "--cat, camera RGB per the camera model (green of the perfect white = 1).",
       {{"reflectance", "NAME|FILE[:column]", "reflectance table, e.g. colorchecker-ohta", ""},
        {"illuminant", "NAME|FILE", "illuminant, e.g. D65 or LED-B3", ""},
        {"observer", "2|10|FILE", "standard observer", "2"},
        {"camera", "NAME|FILE", "camera sensitivities, e.g. canon-eos-200d", ""},
        {"cat", "NAME", "adaptation to D65 for the sRGB values", "bianco-2010"},
        kGridOption,
        kOutsideOption},
       0,
       0,
       runColor,
       colorText});
  return out;
}

}  // namespace skin::cli
