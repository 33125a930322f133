#pragma once
// The interp method's forward model and refinement: the LUT's features interpolated
// multilinearly in its own axes (∛Cm, βm, ∛Ch, Che) are a continuous model with cheap, exact
// derivatives of the interpolant, so a bounded Levenberg-Marquardt on 4 × 4 normal equations
// removes the LUT's quantisation per pixel at a small fraction of the spectral model's cost
// (paper §4.3 searches the LUT; the refinement is ours). What remains is the interpolation error.
#include <array>
#include <string_view>
#include <vector>

#include "core/lut/lut.h"

namespace skin {

// Multilinear in all four axes, or cubic (Catmull-Rom) in βm and Che and linear in ∛Cm and ∛Ch.
enum class Interpolation { Linear, Cubic };
Interpolation parseInterpolation(std::string_view);  // "linear" | "cubic"
std::string_view interpolationName(Interpolation);

class InterpolatedLut {
 public:
  // The first `dims` features of `lut`, feature k scaled by weights[k] (the joint search's blue
  // weight): the same space the nearest-entry search compares in. The LUT must outlive this.
  InterpolatedLut(const Lut& lut, int dims, const std::array<double, 4>& weights,
                  Interpolation order = Interpolation::Linear);

  int dims() const { return dims_; }
  // Axis coordinates of parameters, and back.
  static std::array<double, 4> coordinates(const SkinParameters& p);
  static SkinParameters parameters(const std::array<double, 4>& x);
  // The box the axes span (the model's parameter ranges).
  const std::array<double, 4>& lower() const { return lo_; }
  const std::array<double, 4>& upper() const { return hi_; }
  // Whether axis a has more than one bin (a 2d slice's βm and Che do not).
  bool varies(int a) const { return n_[static_cast<std::size_t>(a)] > 1; }

  // The weighted features f (dims values) at x, clamped to the box, and when `jacobian` is not
  // null their derivatives (dims × 4, row-major) inside x's cell.
  void evaluate(const std::array<double, 4>& x, double* f, double* jacobian) const;

 private:
  const Lut& lut_;
  int dims_;
  std::array<double, 4> weights_{};
  std::array<std::size_t, 4> n_{}, stride_{};
  std::array<double, 4> lo_{}, hi_{}, step_{};
  std::array<const std::vector<double>*, 4> axis_{};
  std::array<bool, 4> uniform_{}, cubic_{};
  void locate(int a, double x, std::size_t& cell, double& t) const;
};

struct InterpRefinement {
  SkinParameters parameters;
  double cost = 0;  // squared distance to the target in the weighted feature space
  int iterations = 0;
};

// Bounded Levenberg-Marquardt from `start` towards the weighted features `target` (dims values):
// a variable on a wall of the box whose gradient points outwards is held there for the step
// (active set), the others are solved on the damped normal equations. `refined[a]` false keeps
// axis a at the start (2d keeps βm and Che). Stops after `iterations` or when a step no longer
// lowers the cost measurably.
InterpRefinement refineOnInterpolated(const InterpolatedLut& model, const double* target,
                                      const SkinParameters& start, int iterations,
                                      std::array<bool, 4> refined = {true, true, true, true});

}  // namespace skin
