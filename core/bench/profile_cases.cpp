// Bench: the scattering profile table's cost and accuracy (docs/rendering.md "Profile tables"):
// the method and spacing against the reference quadrature, the caches, and the resolution
// (nodes, shells) against a render's error.
#include "core/bench/bench.h"
#include "core/bench/render_support.h"
#include "core/maps/maps_ops.h"
#include "core/render/render.h"
#include "core/render/spectral_profiles.h"
#include "core/rig/rig_profile.h"
#include "core/sim/subject.h"

namespace skin::bench {
namespace {

// Where two tables of the same grid differ: the largest relative difference of a node's energy
// within the reach, and the largest and mean share of energy a shape puts in other shells.
nlohmann::json tableError(const ProfileTable& t, const ProfileTable& ref) {
  const auto shells = static_cast<std::size_t>(t.shells());
  double energy = 0, shapeMax = 0, shapeSum = 0;
  for (std::size_t node = 0; node < t.nodes(); ++node)
    for (std::size_t c = 0; c < 3; ++c) {
      energy = std::max(
          energy, std::abs(t.stats()[node].integrated[c] / ref.stats()[node].integrated[c] - 1));
      double d = 0;
      for (std::size_t k = 0; k < shells; ++k) {
        const std::size_t i = (node * 3 + c) * shells + k;
        d += std::abs(t.shapeData()[i] - ref.shapeData()[i]);
      }
      shapeMax = std::max(shapeMax, d / 2);
      shapeSum += d / 2;
    }
  return {{"energy_error_max", energy},
          {"shape_error_max", shapeMax},
          {"shape_error_mean", shapeSum / (3.0 * static_cast<double>(t.nodes()))},
          {"gaussian_fit_error_max", t.maxFitError()},
          {"gaussian_fit_error_mean", t.meanFitError()}};
}

// The table under one light from nothing (no cache), by method and Hankel spacing, against
// the reference quadrature; then from the disk cache, under a new light from cached spectral
// profiles, and the six LEDs from nothing.
std::vector<Result> profileTableCost(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  const int runs = timedRuns(opt);
  ProfileTableOptions o;
  if (opt.quick) o.bins = {3, 1, 3, 1};
  o.caching = {false, false};
  RenderOptions light;
  light.illuminant = "W27";  // the warmest LED: the longest diffusion
  const auto weights = renderWeights(model, rig, light);
  ProfileTableOptions r = o;
  r.method = ProfileMethod::Reference;
  std::shared_ptr<const ProfileTable> ref;
  const double tRef = medianSeconds(
      runs, [&] { ref = profileTableFor(model, weights, r); }, false);
  std::vector<Result> out;
  const nlohmann::json grid = {{"bins", o.bins}, {"shells", o.shells}, {"light", "W27"}};
  auto params = [&](nlohmann::json extra) {
    nlohmann::json p = grid;
    p.update(extra);
    return p;
  };
  out.push_back({"render.profile-table",
                 params({{"method", "reference"}, {"q_samples", r.qSamples}}),
                 tableError(*ref, *ref),
                 tRef,
                 {{"nodes", ref->nodes()}}});
  for (double spacing : {0.1, 0.05, 0.025}) {
    ProfileTableOptions h = o;
    h.hankelSpacing = spacing;
    std::shared_ptr<const ProfileTable> t;
    const double sec = medianSeconds(
        runs, [&] { t = profileTableFor(model, weights, h); }, false);
    out.push_back({"render.profile-table",
                   params({{"method", "hankel"}, {"spacing", spacing}, {"from", "nothing"}}),
                   tableError(*t, *ref),
                   sec,
                   {{"nodes", t->nodes()}, {"frequencies", hankelFrequencies(spacing).size()}}});
    if (opt.log) opt.log("render.profile-table: hankel spacing " + std::to_string(spacing));
  }
  // The default table again, from the disk (primed once) and, as a new light, by weighting the
  // spectral profiles this process keeps.
  ProfileTableOptions disk = o;
  disk.caching = {false, true};
  const auto built = profileTableFor(model, weights, disk);
  std::shared_ptr<const ProfileTable> loaded;
  const double tDisk = medianSeconds(runs, [&] { loaded = profileTableFor(model, weights, disk); });
  out.push_back({"render.profile-table",
                 params({{"method", "hankel"}, {"from", "disk cache"}}),
                 tableError(*loaded, *ref),
                 tDisk,
                 {{"identical_to_built", loaded->shapeData() == built->shapeData()}}});
  const SpectralProfiles spectral =
      SpectralProfiles::build(model, LutAxes::uniform(model.config(), o.bins),
                              ProfileTable::shellEdges(o), o.hankelSpacing);
  std::shared_ptr<const ProfileTable> weighted;
  const double tWeight = medianSeconds(runs, [&] {
    weighted = std::make_shared<const ProfileTable>(
        ProfileTable::fromSpectral(spectral, model, weights, o));
  });
  out.push_back({"render.profile-table",
                 params({{"method", "hankel"}, {"from", "cached spectral profiles (a new light)"}}),
                 tableError(*weighted, *ref),
                 tWeight,
                 {}});
  // The fitted form's ladder of widths (each width wider than a third of a texel is one blur
  // per render): an uneven ten (5, 10, 20, 50 µm …), even ladders a factor 2, 1.8 (the default)
  // and 1.6 apart.
  std::vector<std::pair<std::string, std::vector<double>>> ladders = {
      {"uneven (0.005, 0.01, 0.02, 0.05 .. 3.2)",
       {0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2}}};
  for (double f : {2.0, 1.8, 1.6}) {
    std::vector<double> v;
    for (double x = 0.005; x < 3.3; x *= f) v.push_back(x);
    ladders.push_back({"factor " + std::to_string(f).substr(0, 3), v});
  }
  for (const auto& [name, sigmas] : ladders) {
    ProfileTableOptions g = o;
    g.gaussianSigmasMm = sigmas;
    std::shared_ptr<const ProfileTable> t;
    const double sec = medianSeconds(runs, [&] {
      t = std::make_shared<const ProfileTable>(
          ProfileTable::fromSpectral(spectral, model, weights, g));
    });
    out.push_back({"render.profile-table",
                   params({{"method", "hankel"},
                           {"from", "cached spectral profiles"},
                           {"gaussians", name},
                           {"widths", sigmas.size()}}),
                   {{"gaussian_fit_error_max", t->maxFitError()},
                    {"gaussian_fit_error_mean", t->meanFitError()}},
                   sec,
                   {{"widest_mm", sigmas.back()}}});
  }
  // The six LEDs from nothing: one spectral build, six weightings.
  double worstFit = 0;
  RenderOptions leds;
  leds.profiles = o;
  const double tSix = medianSeconds(
      runs,
      [&] {
        for (const ProfileTable& t : ledTablesFromNothing(model, rig, leds))
          worstFit = std::max(worstFit, t.maxFitError());
      },
      false);
  out.push_back({"render.profile-table",
                 {{"bins", o.bins},
                  {"shells", o.shells},
                  {"light", "six LEDs"},
                  {"method", "hankel"},
                  {"from", "nothing"}},
                 {{"gaussian_fit_error_max", worstFit}},
                 tSix,
                 {{"tables", kLedNames.size()}}});
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: timedRuns(opt) runs
  return out;
}

// Resolution: nodes and shells against a render's ΔE00 (exact gather, W27) with a fine table;
// each table's time from nothing.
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
  o.profiles.caching = {true, false};
  const auto weights = renderWeights(model, rig, o);
  const Image reference = renderMaps(model, maps, rig, o).image;
  std::vector<Result> out;
  out.push_back({"render.profile-resolution",
                 {{"bins", o.profiles.bins}, {"shells", o.profiles.shells}, {"role", "reference"}},
                 {{"delta_e00_median", 0.0}},
                 0.0,
                 {}});
  std::vector<std::pair<std::array<int, 4>, int>> tables = {{{3, 1, 3, 1}, 40}, {{4, 2, 4, 2}, 40},
                                                            {{8, 2, 8, 2}, 40}, {{8, 2, 8, 2}, 16},
                                                            {{8, 2, 8, 2}, 24}, {{8, 2, 8, 2}, 64}};
  if (!opt.quick) tables.push_back({{8, 3, 8, 3}, 40});
  for (const auto& [bins, shells] : tables) {
    RenderOptions t = o;
    t.profiles.bins = bins;
    t.profiles.shells = shells;
    ProfileTableOptions fresh = t.profiles;
    fresh.caching = {false, false};
    std::shared_ptr<const ProfileTable> table;
    const double tBuild = medianSeconds(
        opt, [&] { table = profileTableFor(model, weights, fresh); }, false);
    const Image img = renderMaps(model, maps, rig, t).image;
    nlohmann::json acc = renderDeltaE(reference, img, maps);
    acc["gaussian_fit_error_max"] = table->maxFitError();
    acc["gaussian_fit_error_mean"] = table->meanFitError();
    out.push_back({"render.profile-resolution",
                   {{"bins", bins}, {"shells", shells}},
                   acc,
                   tBuild,
                   {{"nodes", table->nodes()}}});
    if (opt.log) opt.log("render.profile-resolution: " + std::to_string(table->nodes()) + " nodes");
  }
  for (auto& row : out) row.extra["runs"] = timedRuns(opt);  // every time: timedRuns(opt) runs
  return out;
}

}  // namespace

std::vector<Case> profileCases() {
  return {{"render.profile-table",
           "profile table under one light from nothing by method and Hankel spacing (energy and "
           "shape error against the reference quadrature), from the disk cache, as a new light "
           "from cached spectral profiles, and the six LEDs (W27, 8x2x8x2 nodes)",
           profileTableCost},
          {"render.profile-resolution",
           "profile table resolution (nodes, shells): render dE00 against a fine table, and "
           "build time from nothing",
           profileResolution}};
}

}  // namespace skin::bench
