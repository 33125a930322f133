#pragma once
// The relighting renderer (paper §7.1, docs/rendering.md): parameter maps → an image under
// chosen lights with heterogeneous subsurface scattering in texture space — every texel
// gathers irradiance with its own radial profile, so colour comes from the scattering itself —
// plus a separate specular layer. Only the listed effects are computed: an absent effect
// allocates nothing and costs no time (the counters say what ran).
#include <Eigen/Core>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/render/mesh.h"
#include "core/render/profile_table.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin {

enum class RenderEffect {
  Subsurface,        // "sss": per-texel radial profiles in texture space
  Shading,           // "shading": n·l and the inverse square of point lights
  Shadows,           // "shadows": point lights occluded by the height map or the mesh
  Specular,          // "specular": the surface reflection, its own layer
  AmbientOcclusion,  // "ao": the surroundings hiding part of the uniform light
};
RenderEffect parseRenderEffect(std::string_view name);  // throws naming the value and the names
std::string_view renderEffectName(RenderEffect e);
// "sss,specular" → the set; "none" or "" → empty. Throws naming a bad item.
std::set<RenderEffect> parseRenderEffects(std::string_view list);

// How `sss` convolves (docs/rendering.md "Scattering methods"):
//   exact       — each texel gathers with its own tabulated profile (the reference);
//   gaussians   — each texel's profile as its fitted sum of Gaussians of shared widths: one
//                 separable blur per width, blended per texel (the default);
//   homogeneous — one profile for the whole map (at the mean parameters), scaled by each
//                 texel's albedo: the texture-modulation shortcut the paper avoids.
enum class ScatteringMethod { Exact, Gaussians, Homogeneous };
ScatteringMethod parseScatteringMethod(std::string_view name);
std::string_view scatteringMethodName(ScatteringMethod m);

// A uniform sphere of light around the subject, or a point light at a position (mm; for maps:
// x right, y up, z out of the skin, relative to the map's centre; for a mesh: its coordinates).
// `spectrum` empty: the render's illuminant. Intensity 1: irradiance 1 (a white of Y = 1) from
// the uniform light, or at the scene's centre facing a point light.
struct RenderLight {
  bool point = false;
  Eigen::Vector3d positionMm{0, 0, 300};
  std::string spectrum;
  double intensity = 1;
};
// "uniform[:SPD[:I]]" or "point:x,y,z[:SPD[:I]]"; throws naming the text.
RenderLight parseRenderLight(std::string_view text);

// The specular lobe: GGX with height-correlated Smith visibility (Walter et al. 2007, Heitz
// 2014), or the Blinn-Phong lobe of matching width.
enum class SpecularModel { Ggx, BlinnPhong };
SpecularModel parseSpecularModel(std::string_view name);  // "ggx" | "blinn-phong"
std::string_view specularModelName(SpecularModel m);

struct SpecularOptions {
  SpecularModel model = SpecularModel::Ggx;
  double roughness = 0.35;  // perceptual roughness (α = roughness²); a "roughness" channel of
                            // the bundle overrides it per texel
  double intensity = 1;     // × the Fresnel reflectance (F0 = 0.028, n = 1.4); a "specular"
                            // channel of the bundle multiplies it per texel
  // Throws skin::Error naming the field and its value: roughness within (0, 1], intensity ≥ 0.
  void check() const;
};

struct RenderOptions {
  std::string illuminant = "d65-metamer";  // the lights' colour, unless their own
  // The white balance: adapted from this light's white to D65 with the rig's CAT (the camera
  // balanced for the sphere's broadband light, so skin under the red LED looks red, as in the
  // paper's Fig. 1); "illuminant": from the illuminant's own white, as reconstructions.
  std::string whiteBalance = "d65-metamer";
  // Exposure: scale the render so that a perfect white facing the illuminant at intensity 1
  // peaks at 1 in its brightest channel (a camera exposed for each LED, as the paper's Fig. 1;
  // 1 for a white-balanced broadband light). Off: the light's luminance sets the scale.
  bool exposeForWhite = true;
  std::vector<RenderLight> lights = {RenderLight{}};
  std::set<RenderEffect> effects;
  ScatteringMethod scattering = ScatteringMethod::Gaussians;
  ProfileTableOptions profiles;
  SpecularOptions specular;
  double pitchMm = 0;  // texel size of a map; 0: the bundle's pixel_mm, else 0.1 (Antera)
  // Geometry for maps: a height map (mm, the maps' size); none given: the bundle's "height"
  // channel when it has one, else flat.
  std::optional<std::vector<float>> heightMm;
  std::shared_ptr<const Mesh> mesh;  // with UVs over the maps; rendered through `camera`
  ViewCamera camera;
  double aoStrength = 0.5;
  bool layers = false;  // also the diffuse and specular layers as channels
  // The diffuse layer of an earlier render (its RenderResult::diffuseLayer) of the same maps,
  // geometry, view, lights, effects and scattering: reused instead of lit and scattered again,
  // so that a change of roughness or specular intensity recomposes only the specular layer.
  // It must have the view's pixel count × 3 values (else renderMaps throws naming both sizes).
  // Only the specular layer's inputs are computed (its colours and, with shadows or ao, the
  // lights' visibility); no albedo, profiles or scattering; a mesh's `texture` stays empty.
  std::shared_ptr<const std::vector<float>> reuseDiffuse;

  // Throws skin::Error naming the field and its value: no lights, a negative light intensity,
  // ao strength outside 0..1, a negative or non-finite pitch, shadows without a point light, and
  // the specular and profile options' own checks.
  void check() const;
};

struct RenderCounters {
  std::map<std::string, int> effectsRun;  // effect name → light groups it ran for
  std::size_t effectBufferBytes = 0;      // memory the effects allocated beyond the output
  std::size_t profileNodes = 0;           // profiles computed (table nodes; homogeneous: 1)
  std::size_t gatherTaps = 0;             // texel pairs the exact gather visited
  std::size_t blurs = 0;  // separable blurs (each of the light and mask as one 4-channel image)
  std::size_t shadowRays = 0;
};

struct RenderResult {
  Image image;    // linear sRGB (D65-referred), R, G, B (+ diffuse.*, specular.* with layers)
  Image texture;  // meshes: the diffuse layer in texture space (empty for maps)
  RenderCounters counters;
  // The diffuse layer in the view (linear sRGB, balanced and exposed, 3 values per pixel), for
  // RenderOptions::reuseDiffuse; filled by every render (the reused one when reusing).
  std::shared_ptr<const std::vector<float>> diffuseLayer;
  nlohmann::json info = nlohmann::json::object();  // lights, effects, method, profile fit
};

// Throws skin::Error naming what is wrong: a height map of another size, a mesh without UVs,
// an unknown light, a point light inside the surface.
RenderResult renderMaps(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
                        const RenderOptions& options, const JobContext& ctx = {});

// The CIE XYZ weights (3 × grid) of a render's light `spectrum` (empty: the illuminant): the
// renderer scatters in XYZ, whose weights are never negative, so every profile is a positive
// kernel; the white balance to linear sRGB is applied to the result.
Eigen::Matrix<double, 3, Eigen::Dynamic> renderWeights(const SkinModel& model,
                                                       const RigProfile& rig,
                                                       const RenderOptions& options,
                                                       const std::string& spectrum = {});

// Where a table came from: this process, the disk, weighting cached spectral profiles (a new
// light), or computed from nothing.
enum class ProfileSource { Memory, Disk, Weighted, Built };
std::string_view profileSourceName(ProfileSource s);
struct ProfileLookup {
  ProfileSource source = ProfileSource::Built;
  double seconds = 0;             // what this lookup cost
  std::size_t nodesComputed = 0;  // nodes whose spectral profiles were computed
};

// The profile table for a light, cached in this process and on disk (a render under the same
// light and options reuses the table; a new light reuses the spectral profiles; the GUI renders
// repeatedly; options.caching says where it may look). *built: whether anything was computed
// (weighted or built).
std::shared_ptr<const ProfileTable> profileTableFor(
    const SkinModel& model, const Eigen::Matrix<double, 3, Eigen::Dynamic>& channelWeights,
    const ProfileTableOptions& options, const JobContext& ctx = {}, bool* built = nullptr,
    ProfileLookup* lookup = nullptr);

// Ambient occlusion of a height field (mm): the mean height over a box reaching `reachMm` each
// side rising above a point darkens it, fully at 2 mm: factor 1 − strength · clamp(depth / 2).
std::vector<float> heightFieldOcclusion(const std::vector<float>& heightMm, int width, int height,
                                        double pitchMm, double strength, double reachMm = 5.0);

}  // namespace skin
