// The renderer's options: effect, method, light and lobe names, and the options' checks.
#include <algorithm>
#include <cmath>

#include "core/render/render.h"
#include "core/util/error.h"
#include "core/util/parse.h"

namespace skin {

namespace {

constexpr std::pair<RenderEffect, std::string_view> kEffectNames[] = {
    {RenderEffect::Subsurface, "sss"},      {RenderEffect::Shading, "shading"},
    {RenderEffect::Shadows, "shadows"},     {RenderEffect::Specular, "specular"},
    {RenderEffect::AmbientOcclusion, "ao"},
};

}  // namespace

RenderEffect parseRenderEffect(std::string_view name) {
  for (const auto& [e, n] : kEffectNames)
    if (n == name) return e;
  std::string names;
  for (const auto& [e, n] : kEffectNames) names += (names.empty() ? "" : ", ") + std::string(n);
  fail("unknown render effect '", name, "' (effects: ", names, ")");
}

std::string_view renderEffectName(RenderEffect e) {
  for (const auto& [x, n] : kEffectNames)
    if (x == e) return n;
  return "?";
}

std::set<RenderEffect> parseRenderEffects(std::string_view list) {
  std::set<RenderEffect> out;
  if (list == "none") return out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t end = std::min(list.find(',', start), list.size());
    const std::string_view item = list.substr(start, end - start);
    if (!item.empty()) out.insert(parseRenderEffect(item));
    start = end + 1;
  }
  return out;
}

ScatteringMethod parseScatteringMethod(std::string_view name) {
  if (name == "exact") return ScatteringMethod::Exact;
  if (name == "gaussians") return ScatteringMethod::Gaussians;
  if (name == "homogeneous") return ScatteringMethod::Homogeneous;
  fail("unknown scattering method '", name, "' (methods: exact, gaussians, homogeneous)");
}

std::string_view scatteringMethodName(ScatteringMethod m) {
  switch (m) {
    case ScatteringMethod::Exact:
      return "exact";
    case ScatteringMethod::Gaussians:
      return "gaussians";
    case ScatteringMethod::Homogeneous:
      return "homogeneous";
  }
  return "?";
}

SpecularModel parseSpecularModel(std::string_view name) {
  if (name == "ggx") return SpecularModel::Ggx;
  if (name == "blinn-phong") return SpecularModel::BlinnPhong;
  fail("unknown specular model '", name, "' (models: ggx, blinn-phong)");
}

std::string_view specularModelName(SpecularModel m) {
  return m == SpecularModel::BlinnPhong ? "blinn-phong" : "ggx";
}

RenderLight parseRenderLight(std::string_view text) {
  RenderLight light;
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find(':', start);
    parts.emplace_back(text.substr(start, end == std::string_view::npos ? end : end - start));
    if (end == std::string_view::npos) break;
    start = end + 1;
  }
  std::size_t next = 1;
  if (parts[0] == "point") {
    light.point = true;
    if (parts.size() < 2) fail("light '", text, "': a point light needs a position x,y,z in mm");
    const std::vector<double> xyz =
        parseNumberList(parts[1], ',', 3, "light '" + std::string(text) + "' position x,y,z (mm)");
    light.positionMm = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
    next = 2;
  } else if (parts[0] != "uniform") {
    fail("light '", text, "': expected uniform[:SPD[:I]] or point:x,y,z[:SPD[:I]]");
  }
  if (parts.size() > next) light.spectrum = parts[next];
  if (parts.size() > next + 1) {
    light.intensity = parseNumber(parts[next + 1], "light '" + std::string(text) + "' intensity");
    if (!(light.intensity >= 0)) fail("light '", text, "': the intensity must not be negative");
  }
  if (parts.size() > next + 2) fail("light '", text, "': too many ':' fields");
  return light;
}

void SpecularOptions::check() const {
  if (model != SpecularModel::Ggx && model != SpecularModel::BlinnPhong)
    fail("unknown specular model ", static_cast<int>(model), " (models: ggx, blinn-phong)");
  if (!(roughness > 0 && roughness <= 1))
    fail("specular roughness must be within (0, 1], got ", roughness);
  if (!(intensity >= 0) || !std::isfinite(intensity))
    fail("specular intensity must be a finite number >= 0, got ", intensity);
}

void RenderOptions::check() const {
  if (lights.empty()) fail("a render needs at least one light");
  for (const RenderLight& l : lights) {
    if (!(l.intensity >= 0) || !std::isfinite(l.intensity))
      fail("light intensity must be a finite number >= 0, got ", l.intensity);
    if (l.point && !l.positionMm.allFinite()) fail("a point light's position must be finite");
  }
  if (!(aoStrength >= 0 && aoStrength <= 1))
    fail("ao strength must be within 0..1, got ", aoStrength);
  if (!(pitchMm >= 0) || !std::isfinite(pitchMm))
    fail("the pixel pitch must be 0 (the maps' own) or positive, got ", pitchMm, " mm");
  specular.check();
  profiles.check();
  const bool pointLights =
      std::any_of(lights.begin(), lights.end(), [](const RenderLight& l) { return l.point; });
  if (effects.count(RenderEffect::Shadows) && !pointLights)
    fail("shadows need a point light (--light point:x,y,z)");
}

}  // namespace skin
