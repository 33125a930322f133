#pragma once
// Spectra to tristimulus values on the working grid: XYZ = k Σ R(λ) S(λ) x̄(λ) Δλ with
// k = whiteY / Σ S(λ) ȳ(λ) Δλ, so the perfect reflector under S has Y = whiteY (100 by default).
// Rectangle-rule sums over the grid points (CIE 15 summation); the grid decides the range.
#include <Eigen/Core>
#include <span>
#include <string>
#include <string_view>

#include "core/color/conversions.h"
#include "core/spectral/spectrum.h"

namespace skin {

struct Observer {
  std::string name;
  WavelengthGrid grid;
  std::vector<double> x, y, z;
};

// "2" or "cie1931-2", "10" or "cie1964-10", or a file with three columns. Resampled linearly
// (the shipped tables are 5 nm; finer grids interpolate, coarser grids box-average).
Observer loadObserver(std::string_view spec, const WavelengthGrid& grid = {},
                      ResampleMethod method = ResampleMethod::Auto);

// Σ S(λ) cmf(λ) Δλ without normalisation (for emitters and chromaticity).
Vec3 emitterXyz(const Observer& observer, const Spectrum& emitter);

class Colorimeter {
 public:
  Colorimeter(const Observer& observer, const Spectrum& illuminant, double whiteY = 100.0);

  // reflectance must be sampled on grid(); throws skin::Error otherwise.
  Vec3 xyz(std::span<const double> reflectance) const;
  Vec3 xyz(std::span<const float> reflectance) const;
  const Vec3& white() const { return white_; }
  const WavelengthGrid& grid() const { return grid_; }
  // Rows X, Y, Z: the per-wavelength weights k S(λ) cmf(λ) Δλ.
  const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights() const { return weights_; }

 private:
  WavelengthGrid grid_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> weights_;
  Vec3 white_;
};

// A reference white from text: "X,Y,Z" (taken as given), or an illuminant name or file whose
// white is computed with `observer` on its grid, scaled to Y = whiteY.
Vec3 parseWhite(std::string_view text, const Observer& observer, double whiteY = 100.0);

// Loads an emitter (illuminant) spectrum by name or file and resamples it to grid.
Spectrum loadIlluminant(std::string_view spec, const WavelengthGrid& grid = {},
                        OutsideRange fileOutside = OutsideRange::Error,
                        ResampleMethod method = ResampleMethod::Auto);

}  // namespace skin
