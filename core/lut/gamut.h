#pragma once
// How well the model reaches given colours: for each reference CIELAB colour (under one
// illuminant), the nearest model colour by CIEDE2000 (exhaustive over a LUT, then a bounded
// pattern search on the model), and the share within ΔE00 ≤ threshold ("coverage").
#include <string>
#include <vector>

#include "core/lut/lut.h"

namespace skin {

struct NamedLab {
  std::string name;
  Vec3 lab;
};

// Reference colours: a table with columns L, a, b (the first column just numbers the rows) is
// taken as CIELAB; any other table is reflectance, its colours computed under `illuminant`.
std::vector<NamedLab> loadReferenceColours(std::string_view spec, const Spectrum& illuminant);

struct GamutMatch {
  NamedLab reference;
  Vec3 modelLab;
  SkinParameters parameters;
  double deltaE00 = 0;
};

struct GamutReport {
  std::vector<GamutMatch> matches;
  double threshold = 2.0;
  double coverage = 0;  // share of references within the threshold
};

GamutReport modelGamut(const SkinModel& model, const Spectrum& illuminant,
                       const std::vector<NamedLab>& references, const JobContext& ctx = {},
                       std::array<int, 4> searchBins = {48, 10, 48, 4}, double threshold = 2.0);

}  // namespace skin
