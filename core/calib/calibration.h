#pragma once
// What the rig calibrations share (paper Appendix A and C; docs/calibration.md): the chart's
// reflectances and a camera's sensitivities as matrices on one grid, the two solvers (exact
// non-negative least squares and a bounded Levenberg–Marquardt), and the provenance entry each
// calibration adds to the rig profile.
#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "core/color/camera.h"
#include "core/rig/rig_profile.h"

namespace skin {

// 24 × N: the ColorChecker Classic (N. Ohta) reflectances on `grid`.
Eigen::MatrixXd chartReflectances(const WavelengthGrid& grid);
// 3 × N: a camera's R, G, B sensitivities on its grid.
Eigen::Matrix<double, 3, Eigen::Dynamic> cameraSensitivities(const CameraModel& camera);
// 3 × N: the CIE 1931 2° colour-matching functions on `grid`.
Eigen::Matrix<double, 3, Eigen::Dynamic> colourMatching(const WavelengthGrid& grid);

// min ||A x - b||² subject to x ≥ 0, by Lawson and Hanson's active-set method (exact; any
// number of columns). Columns that are linearly dependent stay at 0.
Eigen::VectorXd lawsonHansonNnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                 int maxIterations = 0);

// Bounded Levenberg–Marquardt on residuals r(x) with lower bounds (x ≥ lower): steps are projected
// onto the bounds; the Jacobian is by forward differences. Returns the minimiser and fills the
// final cost ½||r||² and the iterations used.
struct LmResult {
  Eigen::VectorXd x;
  double cost = 0;
  int iterations = 0;
  bool converged = false;
};
LmResult boundedLevenbergMarquardt(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& r,
                                   Eigen::VectorXd x, const Eigen::VectorXd& lower,
                                   int maxIterations = 200, double tolerance = 1e-12);

// A provenance record for the rig profile: what ran, when, with which software, on which inputs
// (`inputs`: [{"file", "sha256"}], hashed by the workflow that read them; null: none), its
// settings, residuals and warnings (an empty list when none: a doubtful calibration is never
// recorded as a clean one).
nlohmann::json provenanceEntry(const std::string& kind, const nlohmann::json& inputs,
                               const nlohmann::json& settings, const nlohmann::json& residuals,
                               const std::vector<std::string>& warnings = {});

}  // namespace skin
