#pragma once
// The LED-sphere rig as the fitting needs it: camera CSS, the six LED spectra, per-channel camera
// response, the broadband condition (D65 metamer or W57 alone), the blue-mix δ, the CAT, and the
// Antera albedo illuminant (paper §4; docs/formats.md "Rig profile").
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "core/color/conversions.h"
#include "core/spectral/spectrum.h"

namespace skin {

// The sphere's LED types in the paper's order.
inline constexpr std::array<const char*, 6> kLedNames = {"W27", "W40",   "W57",
                                                         "Red", "Green", "Blue"};

struct RigProfile {
  std::string name = "default";
  std::string camera = "canon-eos-200d";  // the 800D's closest published proxy (NOTICE)
  // LED sources: a spectrum (NAME|FILE[:column]), "ohno:PEAK_NM:FWHM_NM" (Ohno 2005 parametric
  // LED), or "cct-blend:A,B:KELVIN" (the mix of two emitters with that CCT).
  std::map<std::string, std::string> leds = {
      {"W27", "LED-B1"},      {"W40", "LED-B3"},        {"W57", "cct-blend:LED-B4,LED-B5:5700"},
      {"Red", "ohno:630:20"}, {"Green", "ohno:525:35"}, {"Blue", "ohno:450:20"}};
  Vec3 gamma{1.0, 1.0, 1.0};
  std::string broadband = "d65-metamer";         // or "W57"
  std::map<std::string, double> metamerWeights;  // empty: the spectral NNLS fit to D65
  double blueMixDelta = 1.0;  // ratio of broadband drive between the two shots (Eq. 1)
  std::string cat = "bianco-2010";
  std::string anteraIlluminant = "D65";
  // Each LED's relative intensity α_k (radiance of its peak-normalised spectrum per unit drive,
  // W57 = 1) from the response calibration (Appendix A); empty until calibrated.
  std::map<std::string, double> ledIntensities;
  // One record per calibration that wrote this profile (kind, date, software version, inputs
  // with SHA-256, settings, residuals), oldest first.
  nlohmann::json provenance = nlohmann::json::array();

  static RigProfile defaults() { return {}; }
  nlohmann::json toJson() const;
  static RigProfile fromJson(const nlohmann::json& j, const std::string& source = "rig profile");
  static RigProfile load(const std::filesystem::path& path);
  void save(const std::filesystem::path& path) const;
  std::string hash() const;  // SHA-256 of the canonical JSON

  // Each LED normalised to unit peak on the grid.
  Spectrum ledSpectrum(const std::string& led, const WavelengthGrid& grid = {}) const;
  // LED weights of the broadband light, the largest 1; computed when metamerWeights is empty.
  std::map<std::string, double> broadbandWeights(const WavelengthGrid& grid = {}) const;
  Spectrum broadbandSpectrum(const WavelengthGrid& grid = {}) const;
  Spectrum blueSpectrum(const WavelengthGrid& grid = {}) const { return ledSpectrum("Blue", grid); }
  // Σ w_k · LED_k for LED weights such as {"W57": 1, "Blue": 0.5}.
  Spectrum mixSpectrum(const std::map<std::string, double>& weights,
                       const WavelengthGrid& grid = {}) const;
};

// What the fit and the LED-sphere LUT share, so that photographs and LUT entries go through one
// transform: the camera's linear RGB under the broadband light (perfect white's green = 1),
// mapped to XYZ (Y = 100) by a least-squares matrix fitted on the 24 ColorChecker patches
// (the paper's Appendix B works in XYZ and leaves the camera's matrix open), CIELAB against the
// mapped perfect white; and the camera-blue albedo under the blue LED.
struct RigColorimetry {
  Spectrum broadband;
  Eigen::Matrix<double, 3, Eigen::Dynamic> camera;  // per-wavelength weights of linear camera RGB
  Mat3 cameraToXyz;
  Vec3 white;                // cameraToXyz · (camera RGB of the perfect white)
  std::vector<double> blue;  // weights of the blue albedo (1 for the perfect white)
  double blueWhite = 0;      // blue-LED camera blue of the perfect white, in broadband units
  Vec3 lab(std::span<const double> reflectance) const;
  double blueAlbedo(std::span<const double> reflectance) const;
};
RigColorimetry rigColorimetry(const RigProfile& rig, const WavelengthGrid& grid = {});

// "W57=1,Blue=0.5" → {"W57": 1, "Blue": 0.5}; weights must be finite and ≥ 0.
std::map<std::string, double> parseLedWeights(std::string_view text);

// Ohno (2005) single-LED model, S = (g + 2 g⁵)/3 with g = exp(-((λ-λ0)/w)²) and w = 1.0848·FWHM
// so that the FWHM is the datasheet's (Ohno, Opt. Eng. 44(11), 2005).
Spectrum ohnoLed(double peakNm, double fwhmNm, const WavelengthGrid& grid = {});

// Non-negative least squares by enumerating every subset of columns (exact for few columns).
std::vector<double> nonNegativeLeastSquares(const Eigen::MatrixXd& A, const Eigen::VectorXd& b);
// The same optimum by Lawson & Hanson's active-set method (1974): polynomial in the columns, for
// fits with many of them (the renderer's sums of Gaussians); tested against the subset form.
std::vector<double> nonNegativeLeastSquaresActiveSet(const Eigen::MatrixXd& A,
                                                     const Eigen::VectorXd& b);

}  // namespace skin
