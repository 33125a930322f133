#pragma once
// The simulator's scene (docs/formats.md "Scene file"): subject, lighting, camera and an explicit
// list of effects. An effect that is not listed is not computed at all: no buffer, no time.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "core/rig/rig_profile.h"
#include "core/sim/subject.h"

namespace skin {

enum class Effect {
  Subsurface,        // "sss": lateral subsurface scattering with the model's radial profiles
  Specular,          // "specular": residual specular leakage through the cross-polarisers
  Shading,           // "shading": the normals under the sphere's frontal hemisphere of light
  AmbientOcclusion,  // "ao": occlusion from the height map
  ColorChecker,      // "colorchecker": a ColorChecker Classic placed in the frame
  Defocus,           // "defocus": lens blur
  Vignetting,        // "vignetting": off-axis fall-off
  Noise,             // "noise": photon shot noise and read noise (Poisson-Gaussian)
  Clipping,          // "clipping": saturation at full scale, clipping of negatives
  Response,          // "response": the camera's response curve (per-channel gamma)
  Quantisation,      // "quantisation": the bit depth
};
Effect parseEffect(std::string_view name);  // throws naming the value and listing the names
std::string_view effectName(Effect e);
// Effects in the order they are applied (physical order: scene, optics, sensor, encoding).
const std::vector<Effect>& effectOrder();

struct SceneCamera {
  std::string css;          // empty: the rig's camera
  double whiteLevel = 0.8;  // a perfect white's green at this fraction of full scale (> 1:
                            // overexposed)
  // The light whose perfect white sets that exposure, as LED weights or a spectrum; empty: the
  // scene's first light. A fixed exposure light lets a series of shots keep one exposure while
  // the LEDs change (chart series for the response calibration).
  std::string exposureLight;
  double fullWellElectrons = 20000, readNoiseElectrons = 3;
  Vec3 gamma{1, 1, 1};         // response: value = (white balance × linear)^gamma (Eq. 5)
  Vec3 whiteBalance{1, 1, 1};  // response: per-channel gains before the curve
  int bitDepth = 16;           // quantisation: 8..16
  double vignetting = 0.3;     // fall-off (1 + k r²)⁻² at the corner radius r = 1
  double defocusSigmaPx = 1.5;
  double specularLeak = 0.02;  // fraction of the specular reflection the polarisers pass
  double aoStrength = 0.5;
  std::string format = "exr";  // exr | tiff | png | jpg

  // Throws skin::Error naming the field (as its scene-file key) and its value when outside the
  // ranges of docs/formats.md "Scene file".
  void check() const;
};

struct Scene {
  SubjectSpec subject;
  RigProfile rig;
  // Lighting: "capture-pair" (the broadband and broadband+blue shots of the rig), or LED weights
  // against the rig ("W57=1,Blue=0.5"), or a spectrum (builtin name or file).
  std::string lighting = "capture-pair";
  SceneCamera camera;
  std::set<Effect> effects;
  std::string renderMethod = "lut";  // lut (interpolated camera RGB) | exact
  std::array<int, 4> renderLutBins = {64, 10, 64, 4};
  std::uint64_t noiseSeed = 1;
  // Also a chart shot: a ColorChecker filling the frame under the first light, through the same
  // optics and sensor effects (for calibration).
  bool chartShot = false;

  bool has(Effect e) const { return effects.count(e) > 0; }
  // The subject's and camera's checks, the render method and LUT bins, the noise seed, and a
  // ColorChecker's minimum size; throws skin::Error naming the field and its value.
  void check() const;
  nlohmann::json toJson() const;
  // Throws skin::Error naming `source` and the key at fault. Relative file names (rig, maps:,
  // a lighting spectrum) are taken relative to `base` when given.
  static Scene fromJson(const nlohmann::json& j, const std::string& source = "scene",
                        const std::filesystem::path& base = {});
  static Scene load(const std::filesystem::path& path);
};

}  // namespace skin
