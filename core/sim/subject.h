#pragma once
// Procedural ground-truth subjects for the simulator (issue "synthetic subjects"): parameter maps
// seeded and deterministic at any resolution. Plausible structure, not measured faces: the
// regions and ranges are documented in docs/simulator.md.
#include <cstdint>
#include <string>
#include <vector>

#include "core/io/map_bundle.h"
#include "core/jobs/job.h"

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

// A round feature of a generated subject: a Gaussian g = exp(-d² / 2σ²) of `sigma` pixels
// centred on (x, y) in pixels (pixel (i, j)'s centre is at (i, j)). What it changes:
enum class FeatureKind {
  Spot,     // a freckle or lentigo: Cm × (1 + (strength - 1)·g)
  Mole,     // a Spot that also darkens the blend: betam += (0.97 - betam)·g
  Pore,     // Cm × (1 + strength·g), height - 0.05 mm·g
  Blemish,  // a red patch: Ch + strength·g, Che += (0.5 - Che)·g
};
struct SubjectFeature {
  FeatureKind kind = FeatureKind::Spot;
  double x = 0, y = 0, sigma = 1, strength = 1;
};

// The features the spec's seed scatters, in the order they apply (a face's 90 freckles, 4
// moles and 1500 pores; a patch's 6 blemishes and 10 spots). Throws for maps:FILE or a size
// makeSubject refuses.
std::vector<SubjectFeature> subjectFeatures(const SubjectSpec& spec);

// The feature's footprint: the radius (pixels) beyond which its change to any channel is below
// 2^-24 of the channel's value (half a float32 ulp), and where the subject stops applying it.
double featureReach(const SubjectFeature& feature);

// The subject's maps: Cm, betam, Ch, Che, Che_total, mask, plus `height` (mm) and `normal_x`,
// `normal_y`, `normal_z` for faces and patches, and `vein`, `tattoo` (0..1) when asked for.
// maps:FILE reads the bundle (its size wins over the spec's). Rows run on ctx.threads threads;
// the maps are the same bytes for any thread count.
MapBundle makeSubject(const SubjectSpec& spec, const JobContext& ctx = {});
// A face or patch with these features instead of its seed's (none: the bare skin). Throws for
// maps:FILE and for a feature with a non-finite value or sigma <= 0.
MapBundle makeSubject(const SubjectSpec& spec, const std::vector<SubjectFeature>& features,
                      const JobContext& ctx = {});

struct SkinTypeRange {
  double cmMin, cmMax, betamMin, betamMax;
};
SkinTypeRange skinTypeRange(int type);  // throws for a type outside 1..6

}  // namespace skin
