#pragma once
// The lut-refine method's continuous refinement of a LUT hit on the forward model (paper §4.3:
// the LUT's quantisation removed by a bounded local search).
#include "core/lut/lut.h"

namespace skin {

// Gauss-Newton with a Levenberg damping on (∛Cm, βm, ∛Ch, Che), bounded to the model's box,
// from `start`; the residual is weights·features − target over `dims` features.
SkinParameters refine(const TabulatedSkinModel& fast, const LutCondition& cond,
                      const double* target, const double* weights, int dims, SkinParameters start,
                      int iterations);

}  // namespace skin
