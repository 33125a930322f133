#include "core/skin/model_config.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>

#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {
namespace {

constexpr int kConfigVersion = 1;

// One table drives both directions of the JSON mapping so they cannot drift apart.
template <class Visitor>
void visitNumbers(SkinModelConfig& c, Visitor&& v) {
  v("melanin.eumelanin_K", c.eumelaninK);
  v("melanin.eumelanin_exponent", c.eumelaninExponent);
  v("melanin.pheomelanin_K", c.pheomelaninK);
  v("melanin.pheomelanin_exponent", c.pheomelaninExponent);
  v("baseline.a", c.baselineA);
  v("baseline.b", c.baselineB);
  v("baseline.c_nm", c.baselineC);
  v("baseline.width_nm", c.baselineW);
  v("hemoglobin.grams_per_litre", c.hemoglobinGramsPerLitre);
  v("hemoglobin.molar_mass", c.hemoglobinMolarMass);
  v("hemoglobin.oxygenation", c.oxygenation);
  v("scattering.mie_a", c.scatterMieA);
  v("scattering.mie_exponent", c.scatterMieExponent);
  v("scattering.rayleigh", c.scatterRayleigh);
  v("scattering.rayleigh_exponent", c.scatterRayleighExponent);
  v("scattering.dermis_factor", c.dermisScattering);
  v("layers.epidermis_thickness_mm", c.epidermisThicknessMm);
  v("layers.eta_epidermis", c.etaEpidermis);
  v("layers.eta_dermis", c.etaDermis);
  v("layers.eta_outside", c.etaOutside);
  v("diffusion.pole_tolerance", c.poleTolerance);
  v("ranges.cm_min", c.cm.min);
  v("ranges.cm_max", c.cm.max);
  v("ranges.betam_min", c.betam.min);
  v("ranges.betam_max", c.betam.max);
  v("ranges.ch_min", c.ch.min);
  v("ranges.ch_max", c.ch.max);
  v("ranges.che_min", c.che.min);
  v("ranges.che_max", c.che.max);
}

nlohmann::json::json_pointer pointer(const std::string& dotted) {
  std::string p = "/" + dotted;
  for (char& ch : p)
    if (ch == '.') ch = '/';
  return nlohmann::json::json_pointer(p);
}

}  // namespace

std::string_view layerCombinationName(LayerCombination c) {
  return c == LayerCombination::Directional ? "directional" : "symmetric-dj05";
}

LayerCombination parseLayerCombination(std::string_view s) {
  if (s == "directional") return LayerCombination::Directional;
  if (s == "symmetric-dj05") return LayerCombination::SymmetricDj05;
  fail("layer combination '", s, "': expected directional or symmetric-dj05");
}

nlohmann::json SkinModelConfig::toJson() const {
  nlohmann::json j;
  j["format"] = "skinstudio-model-config";
  j["version"] = kConfigVersion;
  SkinModelConfig copy = *this;
  visitNumbers(copy, [&](const std::string& key, double& v) { j[pointer(key)] = v; });
  j["layers"]["combination"] = std::string(layerCombinationName(combination));
  j["layers"]["entrance_fresnel"] = entranceFresnel;
  if (poleMode == PoleMode::Fixed)
    j["diffusion"]["poles"] = polePairs;
  else
    j["diffusion"]["poles"] = poleMode == PoleMode::Infinite ? "infinite" : "adaptive";
  return j;
}

SkinModelConfig SkinModelConfig::fromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) fail(source, ": a model configuration must be a JSON object");
  if (!j.contains("format") || j["format"] != "skinstudio-model-config")
    fail(source, ": key 'format' must be \"skinstudio-model-config\"");
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() != kConfigVersion)
    fail(source, ": key 'version' must be ", kConfigVersion);
  SkinModelConfig c;
  nlohmann::json known = nlohmann::json::object();
  known["format"] = true;
  known["version"] = true;
  visitNumbers(c, [&](const std::string& key, double& v) {
    known[pointer(key)] = true;
    if (!j.contains(pointer(key))) return;
    const auto& value = j.at(pointer(key));
    if (!value.is_number()) fail(source, ": key '", key, "' must be a number");
    v = value.get<double>();
  });
  known["layers"]["combination"] = true;
  known["layers"]["entrance_fresnel"] = true;
  known["diffusion"]["poles"] = true;
  if (j.contains(pointer("layers.combination"))) {
    const auto& v = j.at(pointer("layers.combination"));
    if (!v.is_string()) fail(source, ": key 'layers.combination' must be a string");
    try {
      c.combination = parseLayerCombination(v.get<std::string>());
    } catch (const Error& e) {
      fail(source, ": key 'layers.combination': ", e.what());
    }
  }
  if (j.contains(pointer("layers.entrance_fresnel"))) {
    const auto& v = j.at(pointer("layers.entrance_fresnel"));
    if (!v.is_boolean()) fail(source, ": key 'layers.entrance_fresnel' must be true or false");
    c.entranceFresnel = v.get<bool>();
  }
  if (j.contains(pointer("diffusion.poles"))) {
    const auto& v = j.at(pointer("diffusion.poles"));
    // Read as unsigned 64-bit and bounded before narrowing: 4294967297 must not become 1.
    if (v.is_number_unsigned() && v.get<std::uint64_t>() <= kMaxPolePairs) {
      c.poleMode = PoleMode::Fixed;
      c.polePairs = static_cast<int>(v.get<std::uint64_t>());
    } else if (v == "infinite") {
      c.poleMode = PoleMode::Infinite;
    } else if (v == "adaptive") {
      c.poleMode = PoleMode::Adaptive;
    } else {
      fail(source, ": key 'diffusion.poles' = ", v.dump(),
           " must be \"infinite\", \"adaptive\" or a pair count from 0 to ", kMaxPolePairs);
    }
  }
  // Reject unknown keys: a typo must not silently fall back to a default.
  const nlohmann::json flat = j.flatten();  // kept alive: items() only references it
  for (const auto& [flatKey, value] : flat.items()) {
    (void)value;
    const nlohmann::json::json_pointer ptr(flatKey);
    if (known.contains(ptr) && known.at(ptr).is_object()) {
      std::string dotted = flatKey.substr(1);
      std::replace(dotted.begin(), dotted.end(), '/', '.');
      fail(source, ": key '", dotted, "' must be an object");
    }
    if (!known.contains(ptr)) {
      std::string dotted = flatKey.substr(1);
      std::replace(dotted.begin(), dotted.end(), '/', '.');
      fail(source, ": unknown key '", dotted, "'");
    }
  }
  try {
    c.validate();
  } catch (const Error& e) {
    fail(source, ": ", e.what());
  }
  return c;
}

SkinModelConfig SkinModelConfig::load(const std::filesystem::path& path) {
  const nlohmann::json j = readJsonFile(path);
  return interpretJson(path.string(), [&] { return fromJson(j, path.string()); });
}

void SkinModelConfig::save(const std::filesystem::path& path) const {
  writeFileAtomic(path, jsonText(toJson(), 2) + "\n");
}

std::string SkinModelConfig::hash() const {
  return sha256Hex(jsonText(toJson()));
}

void SkinModelConfig::validate() const {
  SkinModelConfig copy = *this;
  visitNumbers(copy, [](const std::string& key, double& v) {
    if (!std::isfinite(v)) fail("model configuration: '", key, "' is not finite");
  });
  auto positive = [](double v, const char* key) {
    if (!(v > 0)) fail("model configuration: '", key, "' must be positive, got ", v);
  };
  positive(eumelaninK, "melanin.eumelanin_K");
  positive(pheomelaninK, "melanin.pheomelanin_K");
  positive(hemoglobinGramsPerLitre, "hemoglobin.grams_per_litre");
  positive(hemoglobinMolarMass, "hemoglobin.molar_mass");
  positive(scatterMieA, "scattering.mie_a");
  positive(dermisScattering, "scattering.dermis_factor");
  positive(epidermisThicknessMm, "layers.epidermis_thickness_mm");
  positive(etaEpidermis, "layers.eta_epidermis");
  positive(etaDermis, "layers.eta_dermis");
  positive(etaOutside, "layers.eta_outside");
  positive(baselineW, "baseline.width_nm");
  // Each face's relative index must lie where the diffuse-Fresnel fit holds (diffusion.h); the
  // epidermis-dermis face is seen from both sides.
  requireFresnelFitRange(etaEpidermis / etaOutside,
                         "model configuration: layers.eta_epidermis / layers.eta_outside");
  requireFresnelFitRange(etaEpidermis / etaDermis,
                         "model configuration: layers.eta_epidermis / layers.eta_dermis");
  requireFresnelFitRange(etaDermis / etaEpidermis,
                         "model configuration: layers.eta_dermis / layers.eta_epidermis");
  // Tissue always absorbs: with a = 0 the box can reach σa = 0, where the LUT's log σa grid has no
  // node and the albedo is exactly 1 (DJ06's a is 0.0244 mm⁻¹).
  if (!(baselineA > 0))
    fail("model configuration: baseline.a = ", baselineA,
         " must be positive (the tissue baseline absorption, mm^-1)");
  if (baselineB < 0) fail("model configuration: baseline.b = ", baselineB, " must not be negative");
  if (scatterRayleigh < 0) fail("model configuration: 'scattering.rayleigh' must not be negative");
  if (oxygenation < 0 || oxygenation > 1)
    fail("model configuration: 'hemoglobin.oxygenation' must be in [0, 1]");
  // Below 1e-15 the adaptive criterion asks for digits a double does not have.
  if (!(poleTolerance >= 1e-15 && poleTolerance < 1))
    fail("model configuration: diffusion.pole_tolerance = ", poleTolerance,
         " is outside [1e-15, 1)");
  if (poleMode == PoleMode::Fixed && (polePairs < 0 || polePairs > kMaxPolePairs))
    fail("model configuration: diffusion.poles = ", polePairs, " is outside [0, ", kMaxPolePairs,
         "]");
  auto range = [](const ParameterRange& r, const char* name, double lo, double hi) {
    if (!(r.min >= lo && r.max <= hi && r.min < r.max))
      fail("model configuration: 'ranges.", name, "_min' and 'ranges.", name, "_max' [", r.min,
           ", ", r.max, "] must lie in [", lo, ", ", hi, "] with min < max");
  };

  range(cm, "cm", 0.0, 1.0);
  range(betam, "betam", 0.0, 1.0);
  range(ch, "ch", 0.0, 1.0);
  range(che, "che", 0.0, 1.0);
  if (cm.max + che.max * ch.max >= 1.0)
    fail("model configuration: cm_max + che_max * ch_max must stay below 1");
}

}  // namespace skin
