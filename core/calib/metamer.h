#pragma once
// The D65 metamer of the LED sphere (paper Appendix A, Eq. 4–6; docs/calibration.md): non-negative
// LED amplitudes α minimising w_c·t_c + w_h·t_h, where t_c compares the camera's response to the
// chart under true D65 with its response under the LED mix (through the response γ) and t_h is
// the mean squared CIEDE2000 difference of the chart under D65 and under the mix (CIELAB against
// the D65 white, CIE 1931 2°).
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rig/rig_profile.h"

namespace skin {

struct MetamerOptions {
  std::vector<std::string> leds{kLedNames.begin(), kLedNames.end()};
  // t_c is a sum of 72 squared differences of camera values (perfect white's green = 1); t_h a
  // mean of 24 squared ΔE00. w_c = 100 makes a 1 % camera error weigh about as much as ΔE00 = 1.
  double cameraWeight = 100, perceptualWeight = 1;
  int starts = 20;  // random restarts that confirm the optimum
  std::uint64_t seed = 1;
  double whiteLevel = 0.8;  // the broadband shot's exposure: perfect white's linear green
  double headroom = 0.95;   // highest recorded value (after γ) the broadband+blue shot may reach
  // The minimiser depends only on w_c / w_h. Above kMaxWeight either weight makes the other term
  // less than a millionth of the objective, the same as a weight of 0 (which is accepted); by
  // 1e300 the squared residuals overflow.
  static constexpr double kMaxWeight = 1e6;
  static constexpr int kMaxStarts = 1000;
  // Throws skin::Error naming the option and its value: no LEDs or one listed twice (its weight
  // would be split arbitrarily between the copies), weights outside [0, kMaxWeight] or both 0,
  // starts outside [0, kMaxStarts], a white level or headroom outside (0, 1]. fitMetamer checks.
  void check() const;
};

struct MetamerResult {
  std::vector<std::string> leds;
  std::map<std::string, double> weights;  // amplitudes of the peak-normalised LED spectra, max 1
  std::map<std::string, double> drive;    // weights / α_k, highest = 1 (what the controller sets)
  Spectrum spectrum;                      // Σ weights · LED (perfect white's camera green = 1)
  std::vector<double> deltaE00;           // per patch, D65 vs metamer
  double meanDeltaE00 = 0, maxDeltaE00 = 0;
  double cameraRms = 0;  // RMS camera-value difference (perfect white's green = 1)
  double cameraTerm = 0, perceptualTerm = 0, objective = 0;
  double cctKelvin = 0, duv = 0;
  int startsAgreeing = 0, starts = 0;
  bool converged = false;   // the best run's LM met its tolerance
  double weightSpread = 0;  // largest difference between near-optimal restarts' weights (relative
                            // to the largest weight): how flat the valley is
  double worstStartExcess = 0;  // the worst restart's objective over the best's, minus 1
  // The broadband+blue shot: δ (broadband drive ratio, Eq. 1) and the added blue (as a drive,
  // and as a weight in the units of `weights`, what `led preset --blue` takes), keeping the
  // perfect white's highest channel at or below the headroom.
  double recommendedDelta = 1, recommendedBlueDrive = 1, recommendedBlueWeight = 1;
  double mixWhitePeak = 0;
  // What makes the result doubtful without making it wrong: LEDs the fit cannot tell apart
  // (proportional spectra: their split of the weight is arbitrary), a run that did not converge.
  std::vector<std::string> warnings;
  nlohmann::json toJson() const;
};

// Throws skin::Error naming an unknown LED, or when the LEDs cannot make any light the camera sees.
MetamerResult fitMetamer(const RigProfile& rig, const MetamerOptions& options = {});

// The RGBW comparison of the paper's Fig. 19: all six LEDs, then W57, W40 and W27 each with Red,
// Green and Blue; sorted best (lowest mean ΔE00) first.
std::vector<MetamerResult> rankMetamerSubsets(const RigProfile& rig, MetamerOptions options = {});

}  // namespace skin
