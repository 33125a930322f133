#include "core/spectral/registry.h"

#include <filesystem>

#include "core/spectral/table_io.h"
#include "core/util/error.h"
#include "core/util/sha256.h"
#include "resources/embedded_resources.h"

namespace skin {
namespace {

constexpr std::string_view kCie =
    "CIE 015:2018 Colorimetry (CIE); via Debian colord-data / colour-science";
constexpr std::string_view kLed =
    "CIE LED reference illuminants: CIE 015:2018 Colorimetry, 4th ed., doi:10.25039/TR.015.2018; "
    "values from colour-science (BSD-3-Clause)";
constexpr std::string_view kOhta =
    "ColorChecker spectral reflectances: N. Ohta (1997); data from colour-science (BSD-3-Clause)";
constexpr std::string_view kCanon =
    "Canon camera spectral sensitivities: measured by Weta FX (wetadigital/physlight, "
    "rawtoaces-data), Apache License 2.0; converted from JSON to CSV";
constexpr std::string_view kHb =
    "Hemoglobin molar extinction coefficients: S. Prahl, Oregon Medical Laser Center";
constexpr std::string_view kMel =
    "Melanin extinction coefficients: T. Sarna & H. M. Swartz (1988), tabulated by S. Jacques and "
    "S. Prahl (OMLC); table as distributed in RISE (BSD-style)";

constexpr std::string_view kIllumFile = "resources/spectra/cie_illuminants_5nm.csv";
constexpr std::string_view kLedFile = "resources/spectra/cie_led_illuminants_5nm.csv";
constexpr std::string_view kCamFile = "resources/spectra/camera_ssf_canon_rawtoaces.csv";

// The observers.
void addObservers(std::vector<BuiltinSpectrum>& b) {
  // Colour-matching functions are zero outside 360-830 nm (they are < 1e-6 there).
  b.push_back({"cie1931-2",
               SpectralKind::Observer,
               "resources/spectra/cie1931_2deg_cmf_5nm.csv",
               {"x_bar", "y_bar", "z_bar"},
               {"x_bar", "y_bar", "z_bar"},
               OutsideRange::Zero,
               "CIE 1931 2 degree standard observer, 360-830 nm, 5 nm",
               kCie});
  b.push_back({"cie1964-10",
               SpectralKind::Observer,
               "resources/spectra/cie1964_10deg_cmf_5nm.csv",
               {"x_bar", "y_bar", "z_bar"},
               {"x_bar", "y_bar", "z_bar"},
               OutsideRange::Zero,
               "CIE 1964 10 degree standard observer, 360-830 nm, 5 nm",
               kCie});
}

// The CIE illuminants and LED reference illuminants.
void addEmitters(std::vector<BuiltinSpectrum>& b) {
  // Emitters are tabulated 380-780 nm and emit nothing outside, by this convention.
  static const std::string_view illum[] = {"A",  "C",  "D50", "D55", "D65", "D93", "E",
                                           "F1", "F2", "F3",  "F4",  "F5",  "F6",  "F7",
                                           "F8", "F9", "F10", "F11", "F12"};
  for (auto n : illum)
    b.push_back({n,
                 SpectralKind::Illuminant,
                 kIllumFile,
                 {n},
                 {n},
                 OutsideRange::Zero,
                 "CIE illuminant, relative SPD, 380-780 nm, 5 nm",
                 kCie});
  static const std::pair<std::string_view, std::string_view> leds[] = {
      {"LED-B1", "LED_B1"},     {"LED-B2", "LED_B2"}, {"LED-B3", "LED_B3"},
      {"LED-B4", "LED_B4"},     {"LED-B5", "LED_B5"}, {"LED-BH1", "LED_BH1"},
      {"LED-RGB1", "LED_RGB1"}, {"LED-V1", "LED_V1"}, {"LED-V2", "LED_V2"}};
  for (auto [n, col] : leds)
    b.push_back({n,
                 SpectralKind::Illuminant,
                 kLedFile,
                 {col},
                 {n},
                 OutsideRange::Zero,
                 "CIE LED reference illuminant, relative SPD, 380-780 nm, 5 nm",
                 kLed});
}

// The ColorChecker's reflectances and the cameras' sensitivities.
void addChartAndCameras(std::vector<BuiltinSpectrum>& b) {
  b.push_back(
      {"colorchecker-ohta",
       SpectralKind::Reflectance,
       "resources/spectra/colorchecker_ohta_reflectance.csv",
       {"dark_skin", "light_skin",    "blue_sky",     "foliage",   "blue_flower",  "bluish_green",
        "orange",    "purplish_blue", "moderate_red", "purple",    "yellow_green", "orange_yellow",
        "blue",      "green",         "red",          "yellow",    "magenta",      "cyan",
        "white_9.5", "neutral_8",     "neutral_6.5",  "neutral_5", "neutral_3.5",  "black_2"},
       {"dark_skin", "light_skin",    "blue_sky",     "foliage",   "blue_flower",  "bluish_green",
        "orange",    "purplish_blue", "moderate_red", "purple",    "yellow_green", "orange_yellow",
        "blue",      "green",         "red",          "yellow",    "magenta",      "cyan",
        "white_9.5", "neutral_8",     "neutral_6.5",  "neutral_5", "neutral_3.5",  "black_2"},
       OutsideRange::Clamp,
       "ColorChecker Classic reflectance (N. Ohta), 380-780 nm, 5 nm; nearest value outside",
       kOhta});
  struct CameraColumns {
    std::string_view name, r, g, bl;
  };
  static const CameraColumns cams[] = {
      {"canon-eos-200d", "Canon_EOS_200D_R", "Canon_EOS_200D_G", "Canon_EOS_200D_B"},
      {"canon-eos-200d-ii", "Canon_EOS_200D_II_R", "Canon_EOS_200D_II_G", "Canon_EOS_200D_II_B"},
      {"canon-eos-600d", "Canon_EOS_600D_R", "Canon_EOS_600D_G", "Canon_EOS_600D_B"},
      {"canon-eos-5d-mark-ii", "Canon_EOS_5D_Mark_II_R", "Canon_EOS_5D_Mark_II_G",
       "Canon_EOS_5D_Mark_II_B"}};
  for (const auto& c : cams)
    b.push_back({c.name,
                 SpectralKind::Camera,
                 kCamFile,
                 {c.r, c.g, c.bl},
                 {"R", "G", "B"},
                 OutsideRange::Zero,
                 "camera RGB spectral sensitivity, 380-780 nm, 5 nm (730 nm value held to 780 by "
                 "the source)",
                 kCanon});
}

// The chromophores' absorption and the daylight basis.
void addAbsorbersAndBases(std::vector<BuiltinSpectrum>& b) {
  b.push_back({"hb-oxy",
               SpectralKind::Absorber,
               "resources/spectra/hemoglobin_prahl_molar_extinction.csv",
               {"oxyhemoglobin_HbO2"},
               {"hb-oxy"},
               OutsideRange::Error,
               "oxy-haemoglobin molar extinction, cm^-1/M, 250-1000 nm, 2 nm",
               kHb});
  b.push_back({"hb-deoxy",
               SpectralKind::Absorber,
               "resources/spectra/hemoglobin_prahl_molar_extinction.csv",
               {"deoxyhemoglobin_Hb"},
               {"hb-deoxy"},
               OutsideRange::Error,
               "deoxy-haemoglobin molar extinction, cm^-1/M, 250-1000 nm, 2 nm",
               kHb});
  b.push_back({"eumelanin",
               SpectralKind::Absorber,
               "resources/spectra/melanin_eumelanin_omlc_sarna_swartz.csv",
               {"ext_coeff_cm-1_per_mg_per_ml", "molar_ext_coeff_cm-1_per_M"},
               {"ext_cm-1_per_mg_ml", "molar_ext_cm-1_per_M"},
               OutsideRange::Error,
               "eumelanin extinction, digitised points 210-820 nm",
               kMel});
  b.push_back({"pheomelanin",
               SpectralKind::Absorber,
               "resources/spectra/melanin_pheomelanin_omlc_sarna_swartz.csv",
               {"ext_coeff_cm-1_per_mg_per_ml", "molar_ext_coeff_cm-1_per_M"},
               {"ext_cm-1_per_mg_ml", "molar_ext_cm-1_per_M"},
               OutsideRange::Error,
               "pheomelanin extinction, digitised points 214-829 nm",
               kMel});
  b.push_back({"cie-daylight-basis",
               SpectralKind::Basis,
               "resources/spectra/cie_daylight_basis_S0_S1_S2_5nm.csv",
               {"S0", "S1", "S2"},
               {"S0", "S1", "S2"},
               OutsideRange::Error,
               "CIE daylight basis functions S0, S1, S2, 300-830 nm, 5 nm",
               "CIE daylight basis functions S0, S1, S2: CIE 015 Colorimetry (CIE)"});
}

std::vector<BuiltinSpectrum> makeBuiltins() {
  std::vector<BuiltinSpectrum> b;
  addObservers(b);
  addEmitters(b);
  addChartAndCameras(b);
  addAbsorbersAndBases(b);
  return b;
}

const resources::EmbeddedFile& embedded(std::string_view path) {
  const auto* f = resources::findEmbedded(path);
  if (!f) fail("internal: resource ", path, " was not compiled in");
  return *f;
}

}  // namespace

std::string_view spectralKindName(SpectralKind k) {
  switch (k) {
    case SpectralKind::Observer:
      return "observer";
    case SpectralKind::Illuminant:
      return "illuminant";
    case SpectralKind::Reflectance:
      return "reflectance";
    case SpectralKind::Camera:
      return "camera";
    case SpectralKind::Absorber:
      return "absorber";
    case SpectralKind::Basis:
      return "basis";
  }
  return "unknown";
}

std::span<const BuiltinSpectrum> builtinSpectra() {
  static const std::vector<BuiltinSpectrum> all = makeBuiltins();
  return all;
}

const BuiltinSpectrum* findBuiltin(std::string_view name) {
  for (const auto& b : builtinSpectra())
    if (b.name == name) return &b;
  return nullptr;
}

SpectralTable loadBuiltin(std::string_view name) {
  const BuiltinSpectrum* b = findBuiltin(name);
  if (!b) fail("no builtin spectrum named '", name, "' (see 'skinstudio spectrum list')");
  const SpectralTable whole = parseCsvTable(embedded(b->resource).text(), std::string(b->resource));
  SpectralTable t;
  t.source = std::string(b->name);
  t.wavelengths = whole.wavelengths;
  t.outside = b->outside;
  for (std::size_t i = 0; i < b->sourceColumns.size(); ++i) {
    t.columns.emplace_back(b->columns[i]);
    t.values.push_back(whole.values[whole.columnIndex(b->sourceColumns[i])]);
  }
  return t;
}

LoadedSpectral loadSpectral(std::string_view spec, OutsideRange fileOutside) {
  if (spec.empty()) fail("empty spectrum name");
  auto loadWhole = [&](std::string_view what, LoadedSpectral& out) -> bool {
    if (const BuiltinSpectrum* b = findBuiltin(what)) {
      out.table = loadBuiltin(what);
      out.builtin = b;
      out.sha256 = sha256Hex(embedded(b->resource).text());
      return true;
    }
    std::error_code ec;
    const std::filesystem::path path{std::string(what)};
    if (std::filesystem::is_regular_file(path, ec)) {
      out.table = readSpectralFile(path);
      out.table.outside = fileOutside;
      out.sha256 = sha256File(path);
      return true;
    }
    return false;
  };
  LoadedSpectral out;
  if (loadWhole(spec, out)) return out;
  const std::size_t colon = spec.rfind(':');
  if (colon != std::string_view::npos && colon > 0 && colon + 1 < spec.size()) {
    if (loadWhole(spec.substr(0, colon), out)) {
      out.table = out.table.selectColumn(spec.substr(colon + 1));
      return out;
    }
  }
  const std::string s(spec);
  if (s.find('/') != std::string::npos || s.find('.') != std::string::npos)
    fail(s, ": no such file and no builtin spectrum of that name");
  fail("no builtin spectrum named '", s, "' and no such file (see 'skinstudio spectrum list')");
}

std::vector<ReferenceLab> colorCheckerXriteLabD50(bool after2014) {
  const SpectralTable names = loadBuiltin("colorchecker-ohta");
  const auto& file = embedded("resources/spectra/colorchecker_xrite_lab_d50.csv");
  // The first column is the patch number, not a wavelength, but the CSV reader's rules (strictly
  // increasing positive first column) hold for 1..24.
  const SpectralTable t = parseCsvTable(file.text(), std::string(file.path));
  const std::string suffix = after2014 ? "_D50_after_nov2014" : "_D50_before_nov2014";
  const auto& L = t.values[t.columnIndex("L" + suffix)];
  const auto& a = t.values[t.columnIndex("a" + suffix)];
  const auto& bb = t.values[t.columnIndex("b" + suffix)];
  std::vector<ReferenceLab> out;
  for (std::size_t i = 0; i < t.rows(); ++i)
    out.push_back({names.columns.at(i), {L[i], a[i], bb[i]}});
  return out;
}

}  // namespace skin
