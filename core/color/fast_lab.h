#pragma once
// XYZ → CIELAB for per-pixel loops: the white checked once, the conversion inline, and the cube
// root from fastCbrt (core/util/fast_cbrt.h) instead of glibc's cbrt: about 1.8x as fast as
// xyzToLab, nearly all of it the cube root (`skinstudio bench --filter util.cbrt`).
//
// Results: xyzToLab's formula with a cube root whose float rounding is std::cbrt's for every
// float in the range CIELAB gives it and that is within 3 ulp of it in double, so L*, a*, b* are
// within about 3e-13 of xyzToLab's (not bit-identical: xyzToLab itself keeps glibc's cbrt, whose
// exact bits a finite-difference fit such as the D65 metamer's can depend on). Errors are
// xyzToLab's: a non-finite XYZ or a result that overflows throws its skin::Error.
#include "core/color/conversions.h"
#include "core/util/fast_cbrt.h"

#include <span>

namespace skin {

class FastLab {
 public:
  // Throws as xyzToLab does for a white that is not finite and positive.
  explicit FastLab(const Vec3& white) : white_(white) { xyzToLab(white, white); }

  Vec3 operator()(const Vec3& xyz) const {
    const double fx = f(xyz[0] / white_[0]), fy = f(xyz[1] / white_[1]), fz = f(xyz[2] / white_[2]);
    const Vec3 lab(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
    // A NaN or infinite XYZ, or a ratio that overflows, leaves a non-finite component (an
    // infinite t stays infinite through fastCbrt; a NaN stays NaN): xyzToLab names the error.
    if (!std::isfinite(lab[0] + lab[1] + lab[2])) [[unlikely]]
      return xyzToLab(xyz, white_);
    return lab;
  }

  // out[i] = (*this)(xyz[i]); the spans must have the same size.
  void operator()(std::span<const Vec3> xyz, std::span<Vec3> out) const {
    for (std::size_t i = 0; i < xyz.size(); ++i) out[i] = (*this)(xyz[i]);
  }

  const Vec3& white() const { return white_; }

 private:
  static double f(double t) {
    constexpr double kEpsilon = 216.0 / 24389.0, kKappa = 24389.0 / 27.0;
    return t > kEpsilon ? fastCbrt(t) : (kKappa * t + 16.0) / 116.0;
  }
  Vec3 white_;
};

}  // namespace skin
