#pragma once
// The renderer's stages (internal to core/render): one Renderer per renderMaps call, its
// methods filed by concern — renderer.cpp (geometry, light groups, the pipeline, the view and
// the image), lighting.cpp (irradiance, shadows, occlusion), scattering.cpp (the three sss
// methods), specular_layer.cpp (the specular layer).
#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/color/conversions.h"
#include "core/render/render.h"

namespace skin::render_detail {

// Texture-space geometry: per texel its position, normal, size and whether skin is there.
struct TexelGeometry {
  int width = 0, height = 0;
  std::vector<Eigen::Vector3f> position, normal;  // empty when nothing needs them
  std::vector<float> texelMm;                     // empty: constant `pitchMm`
  double pitchMm = 0.1;
  std::vector<float> heightMm;  // maps with a height field (for shadows and ao)
  Eigen::Vector3d centre{0, 0, 0};
};

// The lights of one spectrum: they share its profiles and albedo.
struct LightGroup {
  std::string spectrumName;
  Spectrum spectrum;
  std::vector<RenderLight> lights;
};

// What each output pixel shows: its texel (SIZE_MAX: nothing) and, through a mesh's camera, the
// texel coordinates of its UV (computed once, for the texel and for the bilinear lookup).
struct ViewMapping {
  bool texture = true;  // texture space (maps), else the mesh through the camera
  int width = 0, height = 0;
  std::vector<std::size_t> texelOf;
  std::vector<double> fx, fy;  // mesh views only
  std::size_t pixels() const { return texelOf.size(); }
};

// The homogeneous method's albedo: tabulated at these LUT bins (∛Cm, βm, ∛Ch, Che) per light and
// interpolated (albedo_table.cpp); Che needs the most nodes (epidermal blood is the most
// nonlinear axis). Largest error over the box 0.75 % (test_render), 0.11 s at 1024².
inline constexpr std::array<int, 4> kAlbedoTableBins = {24, 6, 24, 16};
Image tabulatedAlbedo(const SkinModel& model, const MapBundle& maps,
                      const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                      const JobContext& ctx);

class Renderer {
 public:
  Renderer(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
           const RenderOptions& o, const JobContext& ctx)
      : model_(model), maps_(maps), rig_(rig), o_(o), ctx_(ctx) {}

  RenderResult run();

 private:
  bool has(RenderEffect e) const { return o_.effects.count(e) > 0; }
  void ran(RenderEffect e) { ++result_.counters.effectsRun[std::string(renderEffectName(e))]; }
  bool skin(std::size_t p) const { return mask_[p] >= 0.5f; }
  double texelMm(std::size_t p) const {
    return geo_.texelMm.empty() ? geo_.pitchMm : geo_.texelMm[p];
  }
  SkinParameters parametersAt(std::size_t p) const {
    return model_.checkParameters({cm_[p], betam_[p], ch_[p], che_[p]}, RangePolicy::Clamp);
  }
  double roughnessAt(std::size_t p) const {
    const auto it = maps_.channels.find("roughness");
    return it == maps_.channels.end() ? o_.specular.roughness : it->second[p];
  }
  double specularScaleAt(std::size_t p) const {
    const auto it = maps_.channels.find("specular");
    return o_.specular.intensity * (it == maps_.channels.end() ? 1.0 : it->second[p]);
  }
  // Reports the start of a stage on the whole bar and honours the cancel token.
  void stage(const std::string& what, double fraction) {
    if (ctx_.progress) ctx_.progress(fraction, what);
    if (ctx_.cancelled()) throw Cancelled();
  }
  // Adds the seconds since `since` to the named stage's total (info "stage_seconds") and
  // returns now: where a render's time goes, beside the counters of what ran.
  std::chrono::steady_clock::time_point timed(const char* name,
                                              std::chrono::steady_clock::time_point since) {
    const auto now = std::chrono::steady_clock::now();
    stageSeconds_[name] =
        stageSeconds_.value(name, 0.0) + std::chrono::duration<double>(now - since).count();
    return now;
  }

  // renderer.cpp
  void setUpGeometry(const JobContext& bake);
  void setUpHeightField(bool needsGeometry);
  std::vector<LightGroup> groupLights(const Spectrum& primary) const;
  Image lightAndScatter();
  void lightGroup(std::size_t gi, Image& diffuse);
  std::shared_ptr<const ProfileTable> profilesFor(const LightGroup& g,
                                                  const Eigen::Matrix<double, 3, Eigen::Dynamic>& w,
                                                  const JobContext& span);
  void checkReusedDiffuse(int width, int height) const;
  Image specularLighting();
  Eigen::Vector3d balancedWhite(const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights) const;
  ViewMapping viewMapping(const ViewRaster& raster) const;
  std::vector<float> diffuseView(const Image& diffuse, const ViewMapping& view) const;
  void composeImage(const ViewMapping& view, const std::vector<float>& diffuse,
                    const std::vector<float>& specular);
  nlohmann::json renderInfo(double seconds) const;
  // lighting.cpp
  std::vector<float> irradiance(const LightGroup& g, std::vector<std::vector<float>>* visibility,
                                const JobContext& span);
  std::vector<float> ambientOcclusion(const LightGroup& g, const JobContext& span);
  std::vector<float> meshOcclusion(const JobContext& span);
  std::vector<float> shadows(const RenderLight& l, const JobContext& span);
  // scattering.cpp
  // Each takes the albedo and returns it scattered (in place: no second image).
  Image scatter(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                const JobContext& span);
  Image scatterExact(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                     const JobContext& span);
  Image scatterGaussians(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                         const JobContext& span);
  Image scatterHomogeneous(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                           const JobContext& span);
  SkinParameters meanParameters() const;
  // specular_layer.cpp
  std::vector<float> specularLayer(const ViewMapping& view, const ViewRaster& raster,
                                   const JobContext& span);

  const SkinModel& model_;
  const MapBundle& maps_;
  const RigProfile& rig_;
  const RenderOptions& o_;
  const JobContext& ctx_;
  // The parameter channels (looked up once: a map lookup per texel and channel was a tenth of
  // the blend).
  const float *cm_ = nullptr, *betam_ = nullptr, *ch_ = nullptr, *che_ = nullptr;
  TexelGeometry geo_;
  std::vector<float> mask_;
  std::optional<MeshBvh> bvh_;
  std::vector<LightGroup> groups_;
  Mat3 toSrgb_ = Mat3::Identity();  // XYZ → linear sRGB, white-balanced
  double exposure_ = 1;
  std::vector<Eigen::Vector3d> specularColour_;  // per group: a perfect white, balanced, exposed
  std::vector<std::vector<std::vector<float>>> visibility_;  // per group and light (specular)
  nlohmann::json profileInfo_ = nlohmann::json::array();
  nlohmann::json stageSeconds_ = nlohmann::json::object();
  RenderResult result_;
};

}  // namespace skin::render_detail
