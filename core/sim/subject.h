#pragma once
// Procedural ground-truth subjects for the simulator (issue "synthetic subjects"): parameter maps
// seeded and deterministic at any resolution. Plausible structure, not measured faces: the
// regions and ranges are documented in docs/simulator.md.
#include <cstdint>
#include <string>

#include "core/io/map_bundle.h"

namespace skin {

struct SubjectSpec {
  std::string kind = "face";  // face | patch | maps:FILE
  int width = 512, height = 512;
  int skinType = 2;  // Fitzpatrick-like preset I..VI (1..6): melanin and blend ranges
  std::uint64_t seed = 1;
  bool vein = false, tattoo = false;  // patch only: regions the model cannot represent

  // Throws skin::Error naming the field and its value: the kind, the size (1..16384 a side; a
  // generated subject needs 8), the skin type (1..6), the seed (0..2^53).
  void check() const;
};

// "face", "patch" or "maps:FILE"; throws skin::Error naming the value otherwise.
SubjectSpec parseSubject(const std::string& text);

// The subject's maps: Cm, betam, Ch, Che, Che_total, mask, plus `height` (mm) and `normal_x`,
// `normal_y`, `normal_z` for faces and patches, and `vein`, `tattoo` (0..1) when asked for.
// maps:FILE reads the bundle (its size wins over the spec's).
MapBundle makeSubject(const SubjectSpec& spec);

struct SkinTypeRange {
  double cmMin, cmMax, betamMin, betamMax;
};
SkinTypeRange skinTypeRange(int type);  // throws for a type outside 1..6

}  // namespace skin
