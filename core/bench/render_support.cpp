#include "core/bench/render_support.h"

#include "core/maps/maps_ops.h"
#include "core/render/spectral_profiles.h"

namespace skin::bench {

nlohmann::json renderDeltaE(const Image& reference, const Image& test, const MapBundle& maps) {
  const Image mask = channelImage(maps, "mask");
  const CompareStats s =
      compareImages(reference, InputEncoding::Linear, test, InputEncoding::Linear, &mask);
  return {{"delta_e00_median", s.median}, {"delta_e00_p95", s.p95}, {"delta_e00_max", s.max}};
}

std::vector<ProfileTable> ledTablesFromNothing(const SkinModel& model, const RigProfile& rig,
                                               const RenderOptions& render) {
  const ProfileTableOptions& o = render.profiles;
  const SpectralProfiles spectral =
      SpectralProfiles::build(model, LutAxes::uniform(model.config(), o.bins),
                              ProfileTable::shellEdges(o), o.hankelSpacing);
  std::vector<ProfileTable> tables;
  for (const char* led : kLedNames)
    tables.push_back(
        ProfileTable::fromSpectral(spectral, model, renderWeights(model, rig, render, led), o));
  return tables;
}

}  // namespace skin::bench
