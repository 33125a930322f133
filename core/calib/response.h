#pragma once
// Camera response γ_ch and LED relative intensities α_k from chart shots under each LED at
// several drive levels (Appendix A; docs/calibration.md): DG = g_ch · (t · α_k · s_j,ch,k)^γ_ch
// with s the chart patch's camera signal computed from the camera sensitivities, the LED
// spectrum and the patch reflectance.
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/calib/chart.h"
#include "core/rig/rig_profile.h"

namespace skin {

struct ResponseShot {
  std::string led;
  double intensity = 1;   // relative drive level (or drive × exposure)
  std::vector<Vec3> rgb;  // 24 patch means
  std::vector<bool> saturated;
  std::filesystem::path file;  // empty for synthetic data
};

struct ResponseOptions {
  double blackLevel = 0;  // subtracted from every value (from a dark frame)
  double fullScale = 1;   // the value of saturation (the chart's saturation level)
  // Values outside [min, max] of the range from black to full scale are left out (min > 0).
  double minSignal = 0.02;
  double maxSignal = 0.9;
  std::string reference = "W57";  // α_reference = 1 (the first LED present when it is absent)
  // Throws skin::Error naming the field and its value: a non-finite level, a full scale not
  // above the black level, an empty signal range [min, max] (min must be > 0), no reference
  // name. fitResponse checks.
  void check() const;
};

struct ResponseFit {
  Vec3 gamma{1, 1, 1};
  Vec3 gain{1, 1, 1};                   // g_ch: exposure and the signal's units
  std::map<std::string, double> alpha;  // α_k, reference = 1
  std::string reference;
  std::size_t pointsUsed = 0, leftOutSaturated = 0, leftOutRange = 0;
  double rmsLogResidual = 0, maxLogResidual = 0;  // natural log: ≈ relative error
  std::map<std::string, Vec3> rmsByLed;           // per LED and channel (NaN: no data)
  int iterations = 0;
  bool converged = false;
  std::vector<std::string> warnings;  // e.g. a fit that did not converge; none when all is well
  nlohmann::json toJson() const;
};

// γ ≥ kMinResponseGamma in the fit: a channel's γ at this bound means its values do not grow
// with the light (a uniform or constant series), so the response is not identifiable.
inline constexpr double kMinResponseGamma = 0.05;

// Throws skin::Error when a channel or an LED has no usable point, naming it, or when a
// parameter ends at its bound (γ at kMinResponseGamma, an intensity at its floor).
ResponseFit fitResponse(const std::vector<ResponseShot>& shots, const RigProfile& rig,
                        const ResponseOptions& options = {});

// A chart series at patch level, drawn from the model itself: each LED of `alpha` (its true
// relative intensity) at each drive level, DG = (0.7 · t · α · s / s_white,W57)^γ plus Gaussian
// noise of `noise` (of full scale), clipped to [0, 1] with clipped patches flagged. For tests and
// the bench: what the fit must recover exactly without noise.
std::vector<ResponseShot> renderResponseShots(
    const RigProfile& rig, const Vec3& gamma, const std::map<std::string, double>& alpha,
    double noise, std::uint64_t seed, const std::vector<double>& intensities = {1, 0.5, 0.25});

// Reads a chart series: a folder with manifest.json or the manifest itself (format
// skinstudio-chart-series, as `skinstudio simulate chart-series` writes; shots with file, led and
// intensity, and optionally sha256 which is checked). The chart is found with mcc in the
// brightest shot where it can be (or placed by `corners`) and every shot is sampled there: the
// chart and camera do not move within a series.
std::vector<ResponseShot> readChartSeries(const std::filesystem::path& path,
                                          const std::optional<std::array<double, 8>>& corners,
                                          const ChartOptions& chart = {},
                                          std::vector<std::filesystem::path>* inputs = nullptr);

}  // namespace skin
