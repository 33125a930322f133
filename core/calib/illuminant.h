#pragma once
// The unknown light of a device recovered from one photograph of a ColorChecker (paper Appendix
// C, Eq. 10–11; docs/calibration.md). The camera is known (its sensitivities) or colorimetric:
// CSS = M · CMF (the Luther condition) with M unknown. Two methods:
//  - "ga": the paper's genetic algorithm over the spectrum's samples, fitness Eq. 10 times the
//    roughness factor of Eq. 11 (M or the exposure solved in closed form for each candidate);
//    the residuals are taken on the values decoded to linear (DG^(1/γ)), not on the recorded
//    ones, so that M and the exposure stay linear least-squares problems;
//  - "basis": the spectrum in a non-negative cubic B-spline basis with a second-difference
//    (Tikhonov) penalty, solved by alternating least squares (M in closed form, the spectrum by
//    exact non-negative least squares).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/color/conversions.h"
#include "core/jobs/job.h"
#include "core/spectral/spectrum.h"

namespace skin {

struct IlluminantOptions {
  std::string method = "basis";   // basis | ga
  std::string camera = "luther";  // luther, or a camera (builtin name or file)
  Vec3 gamma{1, 1, 1};            // the camera's response: DG = linear^γ (decoded first)
  double blackLevel = 0;
  // 380-780 nm at 10 nm: the model's whole range, so the spectrum loads as a rig light (the
  // chart tells little beyond 700 nm; those samples come from the smoothness prior).
  WavelengthGrid grid{380, 780, 10};
  // basis
  int basisSize = 20;        // cubic B-splines over the grid
  double smoothness = 1e-3;  // Tikhonov weight, relative to the data term's scale
  int alternations = 200;    // per start (luther)
  // ga
  int population = 160, generations = 400;
  double roughnessScale = 0.05;  // Eq. 11's k: f' = f · (1 + std(ΔS)/k), S scaled to peak 1
  std::uint64_t seed = 1;
  // Throws skin::Error naming the field and its value: an unknown method, an empty camera, a
  // bad grid, a basis size outside 4..grid size, a GA population below 8 or no generation, a
  // response γ that is not finite and positive, a negative smoothness or non-positive roughness
  // scale, no alternation. recoverIlluminant checks.
  void check() const;
};

struct IlluminantResult {
  Spectrum spectrum;  // peak 1 on options.grid
  std::string method, camera;
  Mat3 lutherMatrix = Mat3::Identity();     // CSS = M · CMF (luther), for the peak-1 spectrum
  double rmsResidual = 0;                   // RMS of the linear camera residuals / the white's peak
  std::vector<double> singularValues;       // of the chart's linear map from spectrum to camera,
                                            // normalised to the largest
  int determinableAt1Percent = 0;           // how many of them exceed 1 %
  std::size_t evaluations = 0;              // forward-model evaluations (ga) or alternations
  std::vector<double> patchSingularValues;  // of the 3 × 24 decoded patch values, largest first
  int negativeValuesClamped = 0;  // values below the black level within the noise, taken as 0
  std::vector<std::string> warnings;
  nlohmann::json toJson() const;
};

// Limits of what a chart can identify. Luther: the three channels must vary independently over
// the patches, or M is undetermined (identical grey patches give three equal rows): the 3 × 24
// patch values' condition number σ1/σ3 must not pass kMaxPatchCondition, i.e. the weakest
// colour direction must carry at least 1 % of the strongest. A ColorChecker under daylight,
// tungsten or the rig's LEDs gives about 15 (more by the condition of the camera's M); 24
// identical greys give infinity, with 0.5 % noise a few hundred. Values below the black level
// are noise up to kNegativeNoise of the white patch's peak (clamped to 0, counted and warned
// of); further below, the black level is wrong or the file broken.
inline constexpr double kMaxPatchCondition = 100;
inline constexpr double kNegativeNoise = 0.02;

// `rgb` are the 24 patch values (1 dark skin ... 24 black). Throws skin::Error on a method or
// camera it does not know, non-finite values, a chart that holds no signal, values far below
// the black level, or (Luther) a chart that cannot determine M.
IlluminantResult recoverIlluminant(const std::vector<Vec3>& rgb, const IlluminantOptions& options,
                                   const JobContext& ctx = {});

// How close a recovered spectrum is to the truth: both scaled to the same luminance, the RMS
// difference relative to the truth's peak; the CIE 1931 xy distance; and CIEDE2000 between the
// chart under the truth and under the recovered light (each against its own white).
struct IlluminantScore {
  double spectralRmse = 0, chromaticityError = 0, meanDeltaE00 = 0, maxDeltaE00 = 0;
};
IlluminantScore scoreIlluminant(const Spectrum& recovered, const Spectrum& truth);

// A synthetic chart photograph at patch level: the 24 patches under `light` through a camera
// with sensitivities `css` (3 × N on the light's grid), scaled so the white patch's highest
// channel is 0.8, with Gaussian noise of `noise` (relative to full scale), then the response γ.
std::vector<Vec3> renderChartPatches(const Spectrum& light,
                                     const Eigen::Matrix<double, 3, Eigen::Dynamic>& css,
                                     const Vec3& gamma = {1, 1, 1}, double noise = 0,
                                     std::uint64_t seed = 1);

}  // namespace skin
