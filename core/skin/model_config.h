#pragma once
// Every constant of the four-parameter spectral skin model in one configuration that loads from
// and saves to JSON and has a stable hash (docs/model.md states each choice and its source).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "core/skin/diffusion.h"

namespace skin {

enum class LayerCombination {
  Directional,   // separate ↓ and ↑ slab terms (docs/model.md §3); physically consistent
  SymmetricDj05  // R1 + T1·R2·T1 / (1 - R1·R2) with the ↓ terms, as printed in DJ05
};

struct ParameterRange {
  double min = 0, max = 1;
};

struct SkinModelConfig {
  // Melanin power laws σa = K·λ^exponent (λ in nm, mm⁻¹); convention A (docs/model.md §2).
  double eumelaninK = 6.6e10, eumelaninExponent = -3.33;
  double pheomelaninK = 2.9e14, pheomelaninExponent = -4.75;
  // Baseline σa = a + b·exp(-(λ - c)/w) mm⁻¹ (DJ06).
  double baselineA = 0.0244, baselineB = 8.53, baselineC = 154.0, baselineW = 66.2;
  // Haemoglobin: Prahl's molar extinction (hb-oxy, hb-deoxy) × ln10 × c / M / 10.
  double hemoglobinGramsPerLitre = 150.0, hemoglobinMolarMass = 64500.0, oxygenation = 0.75;
  // Epidermal reduced scattering σs' = a·λ^b + r·λ^e mm⁻¹; the dermis scatters `dermisScattering` ×
  // that.
  double scatterMieA = 14.74, scatterMieExponent = -0.22;
  double scatterRayleigh = 2.2e11, scatterRayleighExponent = -4.0;
  double dermisScattering = 0.5;
  double epidermisThicknessMm = 0.33;  // Gitlina §3 (JSB10 uses 0.25)
  double etaEpidermis = 1.4, etaDermis = 1.4, etaOutside = 1.0;
  // DJ05's printed (symmetric) form is the default: it reaches measured light skin, the
  // directional form does not (docs/model.md "Gamut against real skin").
  LayerCombination combination = LayerCombination::SymmetricDj05;
  // Multiply the albedo by the normal-incidence entrance transmittance 1 - F(0) (cross-polarised
  // capture removes the surface specular; whether the entrance loss remains is open, §9.5).
  bool entranceFresnel = false;
  // Multipole series: "infinite" (closed form, default), "adaptive" (explicit sum to
  // poleTolerance) or a fixed pair count.
  PoleMode poleMode = PoleMode::Infinite;
  int polePairs = 10;
  double poleTolerance = 1e-7;
  ParameterRange cm{0.002, 0.5}, betam{0.0, 1.0}, ch{0.003, 0.32}, che{0.0, 0.6};

  static SkinModelConfig defaults() { return {}; }
  nlohmann::json toJson() const;
  // Unknown keys or wrong types throw skin::Error naming the key; missing keys keep defaults.
  static SkinModelConfig fromJson(const nlohmann::json& j, const std::string& source = "config");
  static SkinModelConfig load(const std::filesystem::path& path);
  void save(const std::filesystem::path& path) const;  // atomic (temp file + rename)
  // SHA-256 of the canonical JSON (sorted keys, shortest round-trip numbers).
  std::string hash() const;
  void validate() const;  // physical sanity; throws skin::Error naming the key
};

std::string_view layerCombinationName(LayerCombination);
LayerCombination parseLayerCombination(std::string_view);

}  // namespace skin
