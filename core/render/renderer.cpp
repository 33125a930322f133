// The renderer's pipeline (paper §7.1, docs/rendering.md): geometry, then per light spectrum
// albedo → irradiance → scattering, white balance, the view, the specular layer, the image.
#include "core/render/renderer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/util/error.h"

namespace skin {

namespace render_detail {

using Vec3d = Eigen::Vector3d;
using Vec3f = Eigen::Vector3f;

void Renderer::setUpGeometry(const JobContext& bakeCtx) {
  geo_.width = maps_.width;
  geo_.height = maps_.height;
  const std::size_t n = maps_.pixelCount();
  mask_ = maps_.channel("mask");
  double pitch = o_.pitchMm;
  if (pitch <= 0) pitch = maps_.metadata.value("pixel_mm", 0.1);
  if (!(pitch > 0) || !std::isfinite(pitch))
    fail("the pixel pitch must be positive, got ", pitch, " mm");
  geo_.pitchMm = pitch;
  const bool needsGeometry = has(RenderEffect::Shading) || has(RenderEffect::Shadows) ||
                             has(RenderEffect::Specular) || has(RenderEffect::AmbientOcclusion);
  if (!o_.mesh) {
    setUpHeightField(needsGeometry);
    return;
  }
  const TextureBake bake = bakeTextureSpace(*o_.mesh, maps_.width, maps_.height, bakeCtx);
  geo_.texelMm = bake.texelMm;
  geo_.position = bake.position;
  geo_.normal = bake.normal;
  std::size_t covered = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (!bake.covered[p]) mask_[p] = 0;
    covered += bake.covered[p] ? 1 : 0;
  }
  if (covered == 0) fail("the mesh's UVs cover no texel of the maps");
  Vec3d lo = Vec3d::Constant(INFINITY), hi = -lo;
  for (const auto& v : o_.mesh->positions) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  geo_.centre = (lo + hi) / 2;
  if (has(RenderEffect::Shadows) || has(RenderEffect::AmbientOcclusion)) bvh_.emplace(*o_.mesh);
}

// Maps: positions on the plane z = height, normals from the height field's central differences.
void Renderer::setUpHeightField(bool needsGeometry) {
  const std::size_t n = maps_.pixelCount();
  if (o_.heightMm) {
    if (o_.heightMm->size() != n)
      fail("the height map has ", o_.heightMm->size(), " pixels, the maps ", maps_.width, "x",
           maps_.height, " (", n, "); it must be the maps' size");
    geo_.heightMm = *o_.heightMm;
  } else if (needsGeometry && maps_.channels.count("height")) {
    geo_.heightMm = maps_.channel("height");
  }
  for (float v : geo_.heightMm)
    if (!std::isfinite(v)) fail("the height map has a value that is not finite");
  if (!needsGeometry) return;
  geo_.position.resize(n);
  geo_.normal.resize(n);
  const int w = maps_.width, h = maps_.height;
  const double pitch = geo_.pitchMm;
  auto height = [&](int x, int y) {
    if (geo_.heightMm.empty()) return 0.0;
    x = std::clamp(x, 0, w - 1);
    y = std::clamp(y, 0, h - 1);
    return static_cast<double>(
        geo_.heightMm[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                      static_cast<std::size_t>(x)]);
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t p =
          static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      geo_.position[p] =
          Vec3f(static_cast<float>((x + 0.5 - w / 2.0) * pitch),
                static_cast<float>((h / 2.0 - y - 0.5) * pitch), static_cast<float>(height(x, y)));
      const double dX = (height(x + 1, y) - height(x - 1, y)) / (2 * pitch);
      const double dY = (height(x, y - 1) - height(x, y + 1)) / (2 * pitch);
      geo_.normal[p] = Vec3d(-dX, -dY, 1).normalized().cast<float>();
    }
  result_.counters.effectBufferBytes += n * 6 * sizeof(float);
}

// Lights grouped by spectrum: each spectrum has its own profiles (scattering depends on
// wavelength) and albedo; the render is their sum.
std::vector<LightGroup> Renderer::groupLights(const Spectrum& primary) const {
  std::vector<LightGroup> groups;
  for (const auto& l : o_.lights) {
    const std::string name = l.spectrum.empty() ? o_.illuminant : l.spectrum;
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const LightGroup& g) { return g.spectrumName == name; });
    if (it == groups.end()) {
      groups.push_back(
          {name, l.spectrum.empty() ? primary : resolveLight(name, rig_, model_.grid()), {}});
      it = groups.end() - 1;
    }
    it->lights.push_back(l);
    if (l.point && !o_.mesh && l.positionMm.z() <= 0)
      fail("a point light must be above the skin (z > 0 mm), got z = ", l.positionMm.z());
  }
  return groups;
}

// A group's profiles: the shared table over the parameter grid, or for the homogeneous method
// the one node at the mean parameters (no grid: its single profile is all the method uses).
std::shared_ptr<const ProfileTable> Renderer::profilesFor(
    const LightGroup& g, const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
    const JobContext& span) {
  std::shared_ptr<const ProfileTable> table;
  ProfileLookup lookup;
  if (o_.scattering == ScatteringMethod::Homogeneous) {
    table = std::make_shared<const ProfileTable>(
        ProfileTable::buildAt(model_, weights, meanParameters(), o_.profiles, span));
    lookup = {ProfileSource::Built, table->buildSeconds(), table->nodes()};
  } else {
    table = profileTableFor(model_, weights, o_.profiles, span, nullptr, &lookup);
  }
  // Nodes whose profiles were computed: none when cached, or when a new light only weights
  // cached spectral profiles.
  result_.counters.profileNodes += lookup.nodesComputed;
  const bool computed =
      lookup.source == ProfileSource::Built || lookup.source == ProfileSource::Weighted;
  profileInfo_.push_back({{"light", g.spectrumName},
                          {"nodes", table->nodes()},
                          {"source", profileSourceName(lookup.source)},
                          {"gaussian_fit_error_max", table->maxFitError()},
                          {"gaussian_fit_error_mean", table->meanFitError()},
                          {"seconds", lookup.seconds},
                          {"build_seconds", computed ? lookup.seconds : 0.0}});
  return table;
}

// One light group's diffuse light, in XYZ, added into `diffuse`.
void Renderer::lightGroup(std::size_t gi, Image& diffuse) {
  const LightGroup& g = groups_[gi];
  const std::size_t n = maps_.pixelCount();
  // Of each light's share of 90 %: albedo 10 %, irradiance 10 %, profiles 50 %, scattering 30 %.
  const double g0 = 0.9 * static_cast<double>(gi) / static_cast<double>(groups_.size());
  const double gw = 0.9 / static_cast<double>(groups_.size());
  stage("lighting " + g.spectrumName, g0);
  const auto weights = renderWeights(model_, rig_, o_, g.spectrumName);
  specularColour_.push_back(balancedWhite(weights));
  auto t = std::chrono::steady_clock::now();
  const JobContext albedoSpan = ctx_.sub(g0, g0 + 0.1 * gw, "albedo");
  Image albedo = o_.scattering == ScatteringMethod::Homogeneous && has(RenderEffect::Subsurface)
                     ? tabulatedAlbedo(model_, maps_, weights, albedoSpan)
                     : albedoImage(model_, maps_, weights, albedoSpan);
  t = timed("albedo", t);
  const std::vector<float> e =
      irradiance(g, has(RenderEffect::Specular) ? &visibility_[gi] : nullptr,
                 ctx_.sub(g0 + 0.1 * gw, g0 + 0.2 * gw));
  t = timed("irradiance", t);
  Image lit;
  if (has(RenderEffect::Subsurface)) {
    const auto table =
        profilesFor(g, weights, ctx_.sub(g0 + 0.2 * gw, g0 + 0.7 * gw, "scattering profiles"));
    t = timed("profiles", t);
    lit = scatter(*table, std::move(albedo), e, ctx_.sub(g0 + 0.7 * gw, g0 + gw));
    t = timed("scattering", t);
  } else {
    lit = std::move(albedo);
    for (std::size_t p = 0; p < n; ++p)
      for (int c = 0; c < 3; ++c) lit.at(p, c) *= e[p];
  }
  if (diffuse.pixels.empty()) {  // the first group: its light is the sum so far (no copy)
    diffuse.pixels = std::move(lit.pixels);
    return;
  }
  for (std::size_t i = 0; i < lit.pixels.size(); ++i) diffuse.pixels[i] += lit.pixels[i];
}

// A perfect white under a group's light, balanced and exposed: the specular layer's colour.
Vec3d Renderer::balancedWhite(const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights) const {
  Vec3d white = Vec3d::Zero();
  for (Eigen::Index i = 0; i < weights.cols(); ++i) white += weights.col(i);
  return exposure_ * toSrgb_ * white;
}

// For a reused diffuse layer: each group's specular colour and, with a specular layer, the
// lights' visibility (shadows and occlusion hide the reflection too). Returns no diffuse.
Image Renderer::specularLighting() {
  visibility_.assign(groups_.size(), {});
  for (std::size_t gi = 0; gi < groups_.size(); ++gi) {
    specularColour_.push_back(
        balancedWhite(renderWeights(model_, rig_, o_, groups_[gi].spectrumName)));
    if (has(RenderEffect::Specular)) irradiance(groups_[gi], &visibility_[gi], ctx_.sub(0, 0.9));
  }
  return {};
}

// Every group lit and scattered in CIE XYZ, summed, then white-balanced to linear sRGB.
Image Renderer::lightAndScatter() {
  const std::size_t n = maps_.pixelCount();
  Image diffuse;
  diffuse.width = maps_.width;
  diffuse.height = maps_.height;
  diffuse.channels = 3;
  diffuse.channelNames = {"R", "G", "B"};
  visibility_.assign(groups_.size(), {});
  for (std::size_t gi = 0; gi < groups_.size(); ++gi) lightGroup(gi, diffuse);
  const Mat3 toView = exposure_ * toSrgb_;
  parallelFor(n, [&](std::size_t b, std::size_t e) {
    for (std::size_t p = b; p < e; ++p) {
      const Vec3 rgb = toView * Vec3(diffuse.at(p, 0), diffuse.at(p, 1), diffuse.at(p, 2));
      for (int c = 0; c < 3; ++c) diffuse.at(p, c) = static_cast<float>(rgb[c]);
    }
  });
  return diffuse;
}

// The view: texture space for maps (orthographic from +z), the camera's raster for a mesh.
ViewMapping Renderer::viewMapping(const ViewRaster& raster) const {
  ViewMapping v;
  v.texture = !o_.mesh;
  v.width = v.texture ? maps_.width : raster.width;
  v.height = v.texture ? maps_.height : raster.height;
  const std::size_t outN = static_cast<std::size_t>(v.width) * static_cast<std::size_t>(v.height);
  v.texelOf.assign(outN, SIZE_MAX);
  if (v.texture) {
    for (std::size_t q = 0; q < outN; ++q)
      if (skin(q)) v.texelOf[q] = q;
    return v;
  }
  v.fx.assign(outN, 0.0);
  v.fy.assign(outN, 0.0);
  for (std::size_t q = 0; q < outN; ++q) {
    if (!raster.covered[q]) continue;
    const double fx = std::clamp(static_cast<double>(raster.uv[q].x()) * maps_.width - 0.5, 0.0,
                                 maps_.width - 1.0);
    const double fy = std::clamp((1 - static_cast<double>(raster.uv[q].y())) * maps_.height - 0.5,
                                 0.0, maps_.height - 1.0);
    v.fx[q] = fx;
    v.fy[q] = fy;
    const std::size_t t =
        static_cast<std::size_t>(std::lround(fy)) * static_cast<std::size_t>(maps_.width) +
        static_cast<std::size_t>(std::lround(fx));
    if (skin(t)) v.texelOf[q] = t;
  }
  return v;
}

// The diffuse layer in the view (3 floats per pixel): texels as they are, or through the
// camera bilinear within the skin, so that texels outside the mask do not bleed in.
std::vector<float> Renderer::diffuseView(const Image& diffuse, const ViewMapping& view) const {
  const std::size_t outN = view.pixels();
  std::vector<float> out(outN * 3, 0.0f);
  for (std::size_t q = 0; q < outN; ++q) {
    if (view.texelOf[q] == SIZE_MAX) continue;
    if (view.texture) {
      for (int c = 0; c < 3; ++c) out[q * 3 + static_cast<std::size_t>(c)] = diffuse.at(q, c);
      continue;
    }
    const double fx = view.fx[q], fy = view.fy[q];
    const int x0 = std::min(static_cast<int>(fx), maps_.width - 2 < 0 ? 0 : maps_.width - 2);
    const int y0 = std::min(static_cast<int>(fy), maps_.height - 2 < 0 ? 0 : maps_.height - 2);
    double sum[3] = {0, 0, 0}, wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int xx = std::min(x0 + dx, maps_.width - 1), yy = std::min(y0 + dy, maps_.height - 1);
        const std::size_t t = static_cast<std::size_t>(yy) * static_cast<std::size_t>(maps_.width) +
                              static_cast<std::size_t>(xx);
        if (!skin(t)) continue;
        const double wt = (dx ? fx - x0 : 1 - (fx - x0)) * (dy ? fy - y0 : 1 - (fy - y0));
        for (int c = 0; c < 3; ++c) sum[c] += wt * diffuse.at(t, c);
        wsum += wt;
      }
    for (int c = 0; c < 3; ++c)
      out[q * 3 + static_cast<std::size_t>(c)] =
          static_cast<float>(wsum > 0 ? sum[c] / wsum : diffuse.at(view.texelOf[q], c));
  }
  return out;
}

// R, G, B = diffuse + specular; with layers also diffuse.* and specular.*.
void Renderer::composeImage(const ViewMapping& view, const std::vector<float>& diffuse,
                            const std::vector<float>& specular) {
  Image& img = result_.image;
  img.width = view.width;
  img.height = view.height;
  img.channelNames = {"R", "G", "B"};
  if (o_.layers) {
    for (const char* c : {"diffuse.R", "diffuse.G", "diffuse.B"}) img.channelNames.emplace_back(c);
    if (has(RenderEffect::Specular))
      for (const char* c : {"specular.R", "specular.G", "specular.B"})
        img.channelNames.emplace_back(c);
  }
  const std::size_t outN = view.pixels();
  img.channels = static_cast<int>(img.channelNames.size());
  img.pixels.assign(outN * static_cast<std::size_t>(img.channels), 0.0f);
  parallelFor(outN, [&](std::size_t b, std::size_t e) {
    for (std::size_t q = b; q < e; ++q)
      for (int c = 0; c < 3; ++c) {
        const float d = diffuse[q * 3 + static_cast<std::size_t>(c)];
        const float s = specular.empty() ? 0.0f : specular[q * 3 + static_cast<std::size_t>(c)];
        img.at(q, c) = d + s;
        if (o_.layers) {
          img.at(q, 3 + c) = d;
          if (!specular.empty()) img.at(q, 6 + c) = s;
        }
      }
  });
}

nlohmann::json Renderer::renderInfo(double seconds) const {
  nlohmann::json lights = nlohmann::json::array();
  for (const auto& l : o_.lights)
    lights.push_back({{"type", l.point ? "point" : "uniform"},
                      {"position_mm", l.point ? nlohmann::json{l.positionMm.x(), l.positionMm.y(),
                                                               l.positionMm.z()}
                                              : nlohmann::json(nullptr)},
                      {"spectrum", l.spectrum.empty() ? o_.illuminant : l.spectrum},
                      {"intensity", l.intensity}});
  nlohmann::json effects = nlohmann::json::array();
  for (RenderEffect e : o_.effects) effects.push_back(renderEffectName(e));
  return {{"illuminant", o_.illuminant},
          {"white_balance", o_.whiteBalance},
          {"lights", lights},
          {"effects", effects},
          {"scattering", scatteringMethodName(o_.scattering)},
          {"pitch_mm", geo_.pitchMm},
          {"geometry", o_.mesh ? "mesh" : (geo_.heightMm.empty() ? "flat" : "height")},
          {"profiles", profileInfo_},
          {"stage_seconds", stageSeconds_},
          {"seconds", seconds}};
}

// A reused diffuse layer must be the view's: 3 values per pixel.
void Renderer::checkReusedDiffuse(int width, int height) const {
  const std::size_t need = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3;
  if (o_.reuseDiffuse->size() != need)
    fail("the reused diffuse layer has ", o_.reuseDiffuse->size(), " values; the view ", width, "x",
         height, " needs ", need, " (3 per pixel)");
}

RenderResult Renderer::run() {
  const auto start = std::chrono::steady_clock::now();
  if (maps_.width <= 0 || maps_.height <= 0) fail("the maps are empty");
  o_.check();
  cm_ = maps_.channel("Cm").data();
  betam_ = maps_.channel("betam").data();
  ch_ = maps_.channel("Ch").data();
  che_ = maps_.channel("Che").data();
  const bool reuse = o_.reuseDiffuse != nullptr;
  if (reuse)
    checkReusedDiffuse(o_.mesh ? o_.camera.width : maps_.width,
                       o_.mesh ? o_.camera.height : maps_.height);
  setUpGeometry(ctx_.sub(0, 0, "baking the mesh"));  // quick: its progress stays at the start
  const WavelengthGrid& grid = model_.grid();
  const Spectrum primary = resolveLight(o_.illuminant, rig_, grid);
  groups_ = groupLights(primary);
  toSrgb_ = whiteBalanceToSrgb(
      model_,
      resolveLight(o_.whiteBalance == "illuminant" ? o_.illuminant : o_.whiteBalance, rig_, grid),
      rig_.cat);
  if (o_.exposeForWhite) {
    const auto w = xyzWeights(model_, primary);
    const Vec3 white = toSrgb_ * Vec3(w.row(0).sum(), w.row(1).sum(), w.row(2).sum());
    if (white.maxCoeff() > 0) exposure_ = 1 / white.maxCoeff();
  }
  auto t = timed("setup", start);
  ViewRaster raster;
  if (o_.mesh) raster = rasterizeView(*o_.mesh, o_.camera, ctx_.sub(0, 0, "rasterising"));
  const ViewMapping view = viewMapping(raster);
  if (reuse) checkReusedDiffuse(view.width, view.height);
  // Reused: no albedo, profiles or scattering; only what the specular layer needs.
  Image diffuse = reuse ? specularLighting() : lightAndScatter();
  t = timed("lighting", t);
  stage("composing", 0.9);
  const JobContext composing = ctx_.sub(0.9, 1.0);
  if (reuse) {
    result_.diffuseLayer = o_.reuseDiffuse;
  } else if (view.texture) {  // the texels are the view: the layer is the image, outside the skin 0
    for (std::size_t q = 0; q < view.pixels(); ++q)
      if (view.texelOf[q] == SIZE_MAX)
        for (int c = 0; c < 3; ++c) diffuse.at(q, c) = 0.0f;
    result_.diffuseLayer = std::make_shared<const std::vector<float>>(std::move(diffuse.pixels));
  } else {
    result_.diffuseLayer = std::make_shared<const std::vector<float>>(diffuseView(diffuse, view));
  }
  std::vector<float> specular;
  if (has(RenderEffect::Specular)) specular = specularLayer(view, raster, composing);
  composeImage(view, *result_.diffuseLayer, specular);
  if (o_.mesh && !reuse) result_.texture = diffuse;
  timed("composing", t);
  result_.info =
      renderInfo(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  result_.info["reused_diffuse"] = reuse;
  stage("done", 1.0);
  return std::move(result_);
}

}  // namespace render_detail

RenderResult renderMaps(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
                        const RenderOptions& options, const JobContext& ctx) {
  render_detail::Renderer r(model, maps, rig, options, ctx);
  return r.run();
}

}  // namespace skin
