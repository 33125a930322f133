#pragma once
// Operations on parameter maps: the paper's physiological edits (§7), reconstruction of the
// albedo under any light, and CIEDE2000 comparison of two images.
#include <optional>
#include <string>

#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/maps/pixels.h"
#include "core/skin/skin_model.h"

namespace skin {

// Strength s: 0 = none, 1 = the paper's edit, continuous beyond; results clamped to the range.
//   tan:    ∛Cm' = ∛Cm + s·(0.1·∛Cm + 0.08)    (×1.1 + 0.08 in cube-root space at s = 1)
//   drain:  ∛Ch' = ∛Ch · 1.5^(−s)               (÷1.5 in cube-root space at s = 1)
//   flush:  Ch'  = Ch · 1.1^s                   (×1.1 at s = 1)
struct EditStrengths {
  double tan = 0, drain = 0, flush = 0;
  // Throws skin::Error naming the edit and its value when a strength is not finite (editMaps
  // checks).
  void check() const;
};
SkinParameters applyEdits(const SkinParameters& p, const EditStrengths& s,
                          const SkinModelConfig& config);
// Edits every masked-in pixel; the metadata records the edit and the source bundle.
MapBundle editMaps(const MapBundle& maps, const EditStrengths& s, const SkinModelConfig& config);

// Albedo under `light`, as linear sRGB (D65-referred, adapted from the light's white with the
// CAT): what the skin looks like under that light after white balance. Masked pixels are 0.
Image reconstructAlbedo(const SkinModel& model, const MapBundle& maps, const Spectrum& light,
                        const std::string& cat = "bianco-2010", const JobContext& ctx = {});
// The linear-sRGB weights (3 × grid) of that reconstruction: rgb = W · reflectance. The white
// balance adapts from `whiteBalance`'s white (the light's own when null) to D65; the light's own
// white has Y = 1, so lights of one render keep their relative brightness.
Eigen::Matrix<double, 3, Eigen::Dynamic> albedoWeights(const SkinModel& model,
                                                       const Spectrum& light,
                                                       const std::string& cat,
                                                       const Spectrum* whiteBalance = nullptr);
// Its two factors: the light's CIE XYZ weights (3 × grid, 2° observer, the light's white at
// Y = 1; never negative) and the white balance from `white`'s white to D65 in linear sRGB.
Eigen::Matrix<double, 3, Eigen::Dynamic> xyzWeights(const SkinModel& model, const Spectrum& light);
Mat3 whiteBalanceToSrgb(const SkinModel& model, const Spectrum& white, const std::string& cat);
// The albedo of every masked-in pixel with the given weights (masked pixels are 0).
Image albedoImage(const SkinModel& model, const MapBundle& maps,
                  const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                  const JobContext& ctx = {});
// A photograph from the rig (camera RGB under the broadband light, decoded per `pixels`) as
// linear sRGB white-balanced to D65 with the rig's CAT: directly comparable with
// reconstructAlbedo under "d65-metamer". Pixels the decoding masks (black, saturated, not finite)
// are black; compare over the maps' mask.
Image photographToLinearSrgb(const Image& photo, const PixelOptions& pixels, const RigProfile& rig,
                             const WavelengthGrid& grid);
// Linear sRGB → display sRGB (encoded), same size, for PNG output.
Image encodeForDisplay(const Image& linearSrgb);

struct CompareStats {
  std::size_t pixels = 0;
  double median = 0, p95 = 0, max = 0, mean = 0;
};
// Per-pixel ΔE00 between two sRGB-referred images (each decoded per its encoding, CIELAB against
// D65), over the mask (pixels < 0.5 excluded). Sizes must match.
CompareStats compareImages(const Image& a, InputEncoding ea, const Image& b, InputEncoding eb,
                           const Image* mask = nullptr, std::vector<float>* deltaEMap = nullptr);

}  // namespace skin
