#pragma once
// A camera as the paper's Appendix A models it: per-channel spectral sensitivity (CSS), exposure,
// optional white-balance gains and a per-channel response exponent γ, DG = (t·s)^γ, where
// s_c = Σ CSS_c(λ) S(λ) R(λ) / Σ CSS_G(λ) S(λ) (so the perfect reflector's linear green is the
// exposure t).
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/color/conversions.h"
#include "core/spectral/spectrum.h"

namespace skin {

struct CameraModel {
  std::string name;
  WavelengthGrid grid;
  std::vector<double> css[3];  // R, G, B on grid
  double exposure = 1.0;
  Vec3 gamma{1.0, 1.0, 1.0};
  std::optional<Vec3> whiteBalance;  // multiplies linear RGB before the response

  // A builtin camera name (e.g. canon-eos-200d) or a file with three columns R, G, B.
  static CameraModel load(std::string_view spec, const WavelengthGrid& grid = {});
  void validate() const;  // throws skin::Error on non-positive exposure/γ or negative gains
};

class CameraSensor {
 public:
  CameraSensor(const CameraModel& camera, const Spectrum& illuminant);

  // Linear response t·wb·s (before γ). Negative values cannot arise from non-negative spectra.
  Vec3 linearRgb(std::span<const double> reflectance) const;
  // Recorded response (t·wb·s)^γ; negative linear values (from negative input spectra) are
  // clamped to 0 before the power, as a sensor cannot record negative light.
  Vec3 rgb(std::span<const double> reflectance) const;
  const CameraModel& camera() const { return camera_; }

 private:
  CameraModel camera_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> weights_;
};

// Least-squares 3×3 matrix M minimising Σ ||M·rgb_j − xyz_j||² over chart patches (linear RGB).
// Needs ≥ 3 patches whose RGB span 3 dimensions; throws skin::Error otherwise.
Mat3 fitRgbToXyzMatrix(std::span<const Vec3> rgb, std::span<const Vec3> xyz);

}  // namespace skin
