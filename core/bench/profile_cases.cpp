// Bench: the scattering profile table's cost and accuracy (docs/rendering.md "Profile tables"):
// its resolution (nodes, shells) against a render's error, and its build time.
#include "core/bench/bench.h"
#include "core/maps/maps_ops.h"
#include "core/render/render.h"
#include "core/sim/subject.h"

namespace skin::bench {
namespace {

nlohmann::json deltaE(const Image& reference, const Image& test, const MapBundle& maps) {
  const Image mask = channelImage(maps, "mask");
  const CompareStats s =
      compareImages(reference, InputEncoding::Linear, test, InputEncoding::Linear, &mask);
  return {{"delta_e00_median", s.median}, {"delta_e00_p95", s.p95}, {"delta_e00_max", s.max}};
}

std::vector<Result> profileResolution(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  SubjectSpec spec;
  spec.width = spec.height = opt.quick ? 96 : 384;
  const MapBundle maps = makeSubject(spec);
  RenderOptions o;
  o.illuminant = "W27";
  o.effects = {RenderEffect::Subsurface};
  o.scattering = ScatteringMethod::Exact;
  o.profiles.bins = opt.quick ? std::array<int, 4>{8, 2, 8, 2} : std::array<int, 4>{12, 4, 12, 4};
  const auto weights = renderWeights(model, rig, o);
  const double tRef = profileTableFor(model, weights, o.profiles)->buildSeconds();
  const Image reference = renderMaps(model, maps, rig, o).image;
  std::vector<Result> out;
  out.push_back({"render.profile-table",
                 {{"bins", o.profiles.bins}, {"shells", o.profiles.shells}, {"role", "reference"}},
                 {{"delta_e00_median", 0.0}},
                 tRef,
                 {}});
  std::vector<std::array<int, 4>> grids = {{3, 1, 3, 1}, {4, 2, 4, 2}, {8, 2, 8, 2}};
  if (!opt.quick) grids.push_back({8, 3, 8, 3});
  for (const auto& bins : grids) {
    RenderOptions t = o;
    t.profiles.bins = bins;
    // The table's own build time (a table the scattering case built is taken from the cache).
    const auto table = profileTableFor(model, weights, t.profiles);
    const double tBuild = table->buildSeconds();
    const Image img = renderMaps(model, maps, rig, t).image;
    nlohmann::json acc = deltaE(reference, img, maps);
    acc["gaussian_fit_error_max"] = table->maxFitError();
    acc["gaussian_fit_error_mean"] = table->meanFitError();
    out.push_back({"render.profile-table",
                   {{"bins", bins}, {"shells", t.profiles.shells}},
                   acc,
                   tBuild,
                   {{"nodes", table->nodes()}}});
    if (opt.log) opt.log("render.profile-table: " + std::to_string(table->nodes()) + " nodes");
  }
  // Shells at 8 × 2 × 8 × 2 nodes: compare with that row's 40 shells.
  for (int shells : {16, 24, 64}) {
    RenderOptions t = o;
    t.profiles.bins = {8, 2, 8, 2};
    t.profiles.shells = shells;
    const double tBuild = profileTableFor(model, weights, t.profiles)->buildSeconds();
    const Image img = renderMaps(model, maps, rig, t).image;
    out.push_back({"render.profile-table",
                   {{"bins", t.profiles.bins}, {"shells", shells}},
                   deltaE(reference, img, maps),
                   tBuild,
                   {}});
  }
  return out;
}

}  // namespace

std::vector<Case> profileCases() {
  return {{"render.profile-table",
           "profile table resolution (nodes, shells): render dE00 against a fine table, and "
           "build time",
           profileResolution}};
}

}  // namespace skin::bench
