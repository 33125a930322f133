// Bench: what relighting's choices cost (issue "relighting with heterogeneous subsurface
// scattering"): the exact per-texel gather against the fitted Gaussians against one
// homogeneous profile, at 512² and 2048², as ΔE00 against the exact render beside the time; the
// profile table's resolution against its error and build time; each effect's cost alone.
#include <cmath>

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
      const double tTable = profileTableFor(model, weights, o.profiles)->buildSeconds();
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
            {"profile_table_seconds", tTable}}});
      if (opt.log)
        opt.log("render.scattering: " + std::string(kind) + " " + std::to_string(size) + " exact");
      for (ScatteringMethod m : {ScatteringMethod::Gaussians, ScatteringMethod::Homogeneous}) {
        o.scattering = m;
        RenderResult r;
        const double t = medianSeconds(
            opt.quick ? 1 : 3, [&] { r = renderMaps(model, maps, rig, o); }, false);
        const Image test = rows == size ? r.image : stripeOf(r.image, y0, rows);
        out.push_back(
            {"render.scattering",
             {{"subject", kind}, {"image", {size, size}}, {"method", scatteringMethodName(m)}},
             deltaE(exact.image, test, rows == size ? maps : stripe(maps, y0, rows)),
             t,
             {{"blurs", r.counters.blurs}}});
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
    const double t = medianSeconds(opt.quick ? 1 : 3, [&] { r = renderMaps(model, maps, rig, o); });
    out.push_back({"render.effects",
                   {{"effects", name}, {"image", {spec.width, spec.height}}},
                   {},
                   t,
                   {{"effect_buffer_bytes", r.counters.effectBufferBytes},
                    {"shadow_rays", r.counters.shadowRays},
                    {"blurs", r.counters.blurs}}});
  }
  return out;
}

}  // namespace

std::vector<Case> renderCases() {
  return {
      {"render.scattering",
       "subsurface scattering: exact per-texel gather vs fitted Gaussians vs one homogeneous "
       "profile, dE00 against exact and time, face and patch at 512 and 2048 (W27)",
       scatteringMethods},
      {"render.effects", "each render effect alone against none (1024, two lights)", effectCosts}};
}

}  // namespace skin::bench
