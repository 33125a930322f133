#pragma once
// 4D look-up tables over (∛Cm, βm, ∛Ch, Che) storing per entry the colour features of one
// measurement condition (paper §3, §4.3), with a versioned, checksummed file format and a cache.
#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/color/colorimetry.h"
#include "core/jobs/job.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin {

// Axis values: Cm and Ch axes hold the cube roots (uniform between the range ends), βm and Che
// are linear. Entry order: Che fastest, then Ch, βm, Cm.
struct LutAxes {
  std::vector<double> cubeRootCm, betam, cubeRootCh, che;
  std::array<std::size_t, 4> sizes() const {
    return {cubeRootCm.size(), betam.size(), cubeRootCh.size(), che.size()};
  }
  std::size_t entries() const;
  static LutAxes uniform(const SkinModelConfig& config, std::array<int, 4> bins);
  static std::array<int, 4> parseBins(std::string_view text);  // "256,10,256,4"
  std::size_t index(std::size_t cmBin, std::size_t betamBin, std::size_t chBin,
                    std::size_t cheBin) const;
  SkinParameters parametersAt(std::size_t entry) const;
  // Multilinear interpolation of per-entry rows (entries × stride values) in (∛Cm, βm, ∛Ch,
  // Che), clamped to the axes; out has stride values.
  void interpolate(const SkinParameters& p, std::span<const float> rows, std::size_t stride,
                   std::span<double> out) const;
};

inline constexpr std::array<int, 4> kDefaultLutBins = {256, 10, 256, 4};

// What each entry stores: a named condition with its feature names and the hashes of what the
// features were computed from.
struct LutCondition {
  std::string name;                   // "led-sphere", "antera", or an illuminant ("D65")
  std::vector<std::string> features;  // e.g. L, a, b, blue
  nlohmann::json hashes = nlohmann::json::object();
  nlohmann::json details = nlohmann::json::object();
  // reflectance on the model grid → features (size features.size())
  std::function<void(std::span<const double>, std::span<float>)> evaluate;
};

// led-sphere: CIELAB under the rig's broadband light (2° observer, against that light's white)
// plus the camera-blue albedo under the blue LED. antera: CIELAB under the rig's Antera
// illuminant. Anything else: CIELAB under that illuminant (name or file).
LutCondition makeLutCondition(const std::string& name, const RigProfile& rig,
                              const WavelengthGrid& grid);

class Lut {
 public:
  static constexpr int kFormatVersion = 2;  // 2: content_sha256 covers header and payload

  LutAxes axes;
  std::string condition;
  std::vector<std::string> featureNames;
  nlohmann::json hashes = nlohmann::json::object();  // model_config, condition inputs, grid
  nlohmann::json details = nlohmann::json::object();
  WavelengthGrid grid;
  std::vector<float> features;  // entries × featureCount
  std::vector<float> spectra;   // entries × grid.size(), or empty

  std::size_t featureCount() const { return featureNames.size(); }
  std::size_t entries() const { return axes.entries(); }
  std::size_t index(std::size_t cm, std::size_t betam, std::size_t ch, std::size_t che) const;
  SkinParameters parametersAt(std::size_t entry) const;
  std::span<const float> featuresAt(std::size_t entry) const;

  // Multilinear interpolation in (∛Cm, βm, ∛Ch, Che), clamped to the axes.
  std::vector<double> interpolate(const SkinParameters& p) const;
  std::vector<double> interpolateSpectrum(const SkinParameters& p) const;
  // The entry nearest in the axes' coordinates.
  std::size_t nearestEntry(const SkinParameters& p) const;
  // The 2D slice at fixed βm and Che bins (Antera remap, paper §5.1).
  Lut slice2d(std::size_t betamBin, std::size_t cheBin) const;

  std::size_t payloadBytes() const { return (features.size() + spectra.size()) * sizeof(float); }
  nlohmann::json info() const;  // header fields for `lut info`

  // Atomic write; the header records axes, condition, hashes and the payload's SHA-256.
  void save(const std::filesystem::path& path) const;
  // Throws skin::Error naming the file on a bad magic, version, header, size or checksum.
  static Lut load(const std::filesystem::path& path);

 private:
  std::vector<double> interpolateRows(const SkinParameters& p, const std::vector<float>& data,
                                      std::size_t stride) const;
};

struct LutBuildOptions {
  std::array<int, 4> bins = kDefaultLutBins;
  bool spectra = false;
  int epidermisTableSamples = 2048;  // 0: exact multipole at every entry (slow; for the bench)
  // Throws skin::Error naming the field and its value: bins outside 1..4096 (Cm and Ch need
  // 2), an epidermis table of 1 or fewer than 0 samples. buildLut and cachedLut check.
  void check() const;
};

Lut buildLut(const SkinModel& model, const LutCondition& condition, const LutBuildOptions& options,
             const JobContext& ctx = {});

// The user cache folder for LUTs ($XDG_CACHE_HOME/skinstudio/lut or ~/.cache/skinstudio/lut).
std::filesystem::path lutCacheDirectory();
// A condition name made safe for a cache file name: anything but letters, digits and '-' is '_'.
std::string cacheSafeName(std::string_view condition);
// Loads the cached LUT whose hashes match, or builds and caches it. A corrupt or mismatched
// cache file is reported through `log` and rebuilt, never used.
// `file`, when given, receives the cache file's path.
Lut cachedLut(const SkinModel& model, const LutCondition& condition, const LutBuildOptions& options,
              const JobContext& ctx = {}, const std::function<void(const std::string&)>& log = {},
              std::filesystem::path* file = nullptr);

}  // namespace skin
