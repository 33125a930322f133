// Bench: what relighting's choices cost (issue "relighting with heterogeneous subsurface
// scattering"): the exact per-texel gather against the fitted Gaussians against one
// homogeneous profile, at 512² and 2048², as ΔE00 against the exact render beside the time; the
// profile table's resolution against its error and build time; each effect's cost alone; a
// relight at 1024² under a new light (issue 26), each method beside its ΔE00 against exact.
#include <algorithm>
#include <cmath>

#include "core/bench/bench.h"
#include "core/bench/render_support.h"
#include "core/maps/maps_ops.h"
#include "core/render/render.h"
#include "core/rig/rig_profile.h"
#include "core/sim/subject.h"

namespace skin::bench {
namespace {

// Rows [y0, y0 + rows) of a bundle: the exact gather at 2048² is timed on a stripe and
// extrapolated (its cost per texel does not depend on the row).
MapBundle stripe(const MapBundle& m, int y0, int rows) {
  MapBundle s;
  s.width = m.width;
  s.height = rows;
  s.metadata = m.metadata;
  const std::size_t from = static_cast<std::size_t>(y0) * static_cast<std::size_t>(m.width);
  for (const auto& [name, values] : m.channels)
    s.channels[name].assign(values.begin() + static_cast<std::ptrdiff_t>(from),
                            values.begin() + static_cast<std::ptrdiff_t>(from + s.pixelCount()));
  return s;
}

Image stripeOf(const Image& img, int y0, int rows) {
  Image s = img;
  s.height = rows;
  const std::size_t stride =
      static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.channels);
  s.pixels.assign(
      img.pixels.begin() + static_cast<std::ptrdiff_t>(stride * static_cast<std::size_t>(y0)),
      img.pixels.begin() +
          static_cast<std::ptrdiff_t>(stride * static_cast<std::size_t>(y0 + rows)));
  return s;
}

std::vector<Result> scatteringMethods(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  std::vector<Result> out;
  const std::vector<int> sizes = opt.quick ? std::vector<int>{128} : std::vector<int>{512, 2048};
  for (const char* kind : {"face", "patch"}) {
    for (int size : sizes) {
      SubjectSpec spec;
      spec.kind = kind;
      spec.width = spec.height = size;
      const MapBundle maps = makeSubject(spec);
      RenderOptions o;
      o.illuminant = "W27";  // the warmest LED: the longest diffusion, the hardest case
      o.effects = {RenderEffect::Subsurface};
      // The profile table is built once (cached) and timed apart.
      renderMaps(model, maps, rig, [&] {
        RenderOptions none = o;
        none.effects.clear();
        return none;
      }());
      const auto weights = renderWeights(model, rig, o);
      // From nothing (a cached table would report no build); the median of timedRuns(opt).
      const double tTable = medianSeconds(
          opt, [&] { ProfileTable::build(model, weights, o.profiles); }, false);
      // The exact reference: whole at 512², on a centred stripe of 128 rows at 2048².
      const int rows = size > 512 ? 128 : size;
      const int y0 = (size - rows) / 2;
      o.scattering = ScatteringMethod::Exact;
      RenderResult exact;
      const double tStripe = wallSeconds(
          [&] { exact = renderMaps(model, rows == size ? maps : stripe(maps, y0, rows), rig, o); });
      const double tExact = tStripe * size / rows;
      out.push_back(
          {"render.scattering",
           {{"subject", kind}, {"image", {size, size}}, {"method", "exact"}},
           {{"delta_e00_median", 0.0}, {"delta_e00_max", 0.0}},
           tExact,
           {{"extrapolated_from_rows",
             rows < size ? nlohmann::json(rows) : nlohmann::json(nullptr)},
            {"gather_taps", exact.counters.gatherTaps * static_cast<std::size_t>(size / rows)},
            {"profile_table_seconds", tTable},
            {"profile_table_runs", timedRuns(opt)},
            // The exact gather is the reference, timed once (about 10 s a stripe at 2048²).
            {"runs", 1}}});
      if (opt.log)
        opt.log("render.scattering: " + std::string(kind) + " " + std::to_string(size) + " exact");
      for (ScatteringMethod m : {ScatteringMethod::Gaussians, ScatteringMethod::Homogeneous}) {
        o.scattering = m;
        RenderResult r;
        const double t = medianSeconds(
            opt, [&] { r = renderMaps(model, maps, rig, o); }, false);
        const Image test = rows == size ? r.image : stripeOf(r.image, y0, rows);
        out.push_back(
            {"render.scattering",
             {{"subject", kind}, {"image", {size, size}}, {"method", scatteringMethodName(m)}},
             renderDeltaE(exact.image, test, rows == size ? maps : stripe(maps, y0, rows)),
             t,
             {{"blurs", r.counters.blurs}, {"runs", timedRuns(opt)}}});
      }
    }
  }
  return out;
}

std::vector<Result> effectCosts(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  SubjectSpec spec;
  spec.width = spec.height = opt.quick ? 128 : 1024;
  const MapBundle maps = makeSubject(spec);
  std::vector<Result> out;
  RenderOptions base;
  base.lights = {parseRenderLight("point:-80,60,250"), parseRenderLight("uniform::0.3")};
  renderMaps(model, maps, rig, [&] {
    RenderOptions s = base;
    s.effects = {RenderEffect::Subsurface};
    return s;
  }());  // builds the profile table once
  const std::vector<std::pair<std::string, std::set<RenderEffect>>> cases = {
      {"none", {}},
      {"sss", {RenderEffect::Subsurface}},
      {"shading", {RenderEffect::Shading}},
      {"shadows", {RenderEffect::Shadows}},
      {"specular", {RenderEffect::Specular}},
      {"ao", {RenderEffect::AmbientOcclusion}},
      {"all",
       {RenderEffect::Subsurface, RenderEffect::Shading, RenderEffect::Shadows,
        RenderEffect::Specular, RenderEffect::AmbientOcclusion}}};
  for (const auto& [name, effects] : cases) {
    RenderOptions o = base;
    o.effects = effects;
    RenderResult r;
    const double t = medianSeconds(opt, [&] { r = renderMaps(model, maps, rig, o); });
    out.push_back({"render.effects",
                   {{"effects", name}, {"image", {spec.width, spec.height}}},
                   {},
                   t,
                   {{"effect_buffer_bytes", r.counters.effectBufferBytes},
                    {"shadow_rays", r.counters.shadowRays},
                    {"blurs", r.counters.blurs},
                    {"runs", timedRuns(opt)}}});
  }
  return out;
}

double pitchOf(const MapBundle& maps) {
  return maps.metadata.value("pixel_mm", 0.1);
}

// The exact gather on rows [y0, y0 + rows) of `maps`, computed on a stripe reaching one profile
// reach (8 mm) beyond them on both sides so that the compared rows see all their light.
Image exactRows(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
                RenderOptions o, int y0, int rows, std::size_t* taps, double* seconds) {
  const int margin = static_cast<int>(std::ceil(o.profiles.reachMm / pitchOf(maps)));
  const int lo = std::max(0, y0 - margin), hi = std::min(maps.height, y0 + rows + margin);
  o.scattering = ScatteringMethod::Exact;
  RenderResult r;
  *seconds = wallSeconds([&] { r = renderMaps(model, stripe(maps, lo, hi - lo), rig, o); });
  *taps = r.counters.gatherTaps;
  return stripeOf(r.image, y0 - lo, rows);
}

// A relight under a light from nothing (issue 26): the Gaussian render with the profile
// caches off (ProfileCaching: nothing from this process or the disk), so every timed render
// builds its table (its time also reported apart); homogeneous builds its one node in every
// render anyway. The six-LED row is timed with its tables at hand, and their time from nothing
// (one spectral build, six weightings) added.
std::vector<Result> relight(const Options& opt) {
  const SkinModel model;
  const RigProfile rig;
  SubjectSpec spec;
  spec.width = spec.height = opt.quick ? 128 : 1024;
  const MapBundle maps = makeSubject(spec);
  const int runs = timedRuns(opt);
  const int rows = opt.quick ? spec.height : 16, y0 = (spec.height - rows) / 2;
  RenderOptions o;
  o.illuminant = "W40";
  o.effects = {RenderEffect::Subsurface};
  std::size_t taps = 0;
  double tExact = 0;
  const MapBundle rowMaps = stripe(maps, y0, rows);
  const Image exact = exactRows(model, maps, rig, o, y0, rows, &taps, &tExact);
  std::vector<Result> out;
  const nlohmann::json image = {spec.width, spec.height};
  out.push_back({"render.relight",
                 {{"method", "exact"}, {"image", image}, {"light", o.illuminant}},
                 {{"delta_e00_median", 0.0}, {"delta_e00_max", 0.0}},
                 tExact,
                 {{"rows", rows},
                  {"rows_computed",
                   std::min(spec.height, rows + 2 * static_cast<int>(std::ceil(o.profiles.reachMm /
                                                                               pitchOf(maps))))},
                  {"gather_taps", taps},
                  {"runs", 1}}});  // the reference, timed once
  for (ScatteringMethod m : {ScatteringMethod::Gaussians, ScatteringMethod::Homogeneous}) {
    RenderOptions fresh = o;
    fresh.scattering = m;
    fresh.profiles.caching = {false, false};
    RenderResult r;
    std::vector<double> tables;
    const double t = medianSeconds(runs, [&] {
      r = renderMaps(model, maps, rig, fresh);
      tables.push_back(r.info["profiles"][0]["seconds"].get<double>());
    });
    std::nth_element(tables.begin(),
                     tables.begin() + static_cast<std::ptrdiff_t>(tables.size() / 2), tables.end());
    const double table = tables[tables.size() / 2];
    out.push_back({"render.relight",
                   {{"method", scatteringMethodName(m)}, {"image", image}, {"light", o.illuminant}},
                   renderDeltaE(exact, stripeOf(r.image, y0, rows), rowMaps),
                   t,
                   {{"render_seconds", t - table},
                    {"profile_table_seconds", table},
                    {"profile_source", r.info["profiles"][0]["source"]},
                    {"profile_nodes", r.counters.profileNodes},
                    {"blurs", r.counters.blurs},
                    {"stage_seconds", r.info["stage_seconds"]},
                    {"runs", runs}}});
    if (opt.log) opt.log("render.relight: " + std::string(scatteringMethodName(m)));
  }
  // The six LEDs, one render each (as `render --illuminant leds`), Gaussians; ΔE00 of the
  // warmest (W27: the longest diffusion) against its exact gather.
  o.scattering = ScatteringMethod::Gaussians;
  // Their tables as a process makes them from nothing: the spectral profiles once, weighted for
  // each LED (what profileTableFor does on a cold cache).
  const double tTables = medianSeconds(
      runs, [&] { ledTablesFromNothing(model, rig, o); }, false);
  for (const char* led : kLedNames)
    profileTableFor(model, renderWeights(model, rig, o, led), o.profiles);
  std::vector<RenderResult> row(kLedNames.size());
  const double tRow = medianSeconds(runs, [&] {
    for (std::size_t i = 0; i < kLedNames.size(); ++i) {
      RenderOptions l = o;
      l.illuminant = kLedNames[i];
      row[i] = renderMaps(model, maps, rig, l);
    }
  });
  RenderOptions warm = o;
  warm.illuminant = kLedNames[0];
  const Image exactWarm = exactRows(model, maps, rig, warm, y0, rows, &taps, &tExact);
  out.push_back({"render.relight",
                 {{"method", "gaussians"}, {"image", image}, {"light", "leds"}},
                 renderDeltaE(exactWarm, stripeOf(row[0].image, y0, rows), rowMaps),
                 tRow + tTables,
                 {{"render_seconds", tRow},
                  {"profile_table_seconds", tTables},
                  {"lights", 6},
                  {"runs", runs}}});
  return out;
}

}  // namespace

std::vector<Case> renderCases() {
  return {
      {"render.scattering",
       "subsurface scattering: exact per-texel gather vs fitted Gaussians vs one homogeneous "
       "profile, dE00 against exact and time, face and patch at 512 and 2048 (W27)",
       scatteringMethods},
      {"render.effects", "each render effect alone against none (1024, two lights)", effectCosts},
      {"render.relight",
       "a 1024 face under a new light (W40): Gaussians with the table built from nothing, "
       "homogeneous, the six-LED row; dE00 against the exact gather on 16 centre rows",
       relight}};
}

}  // namespace skin::bench
