#pragma once
// A capture preset: the protocol a session runs (docs/formats.md "Capture preset"). The default
// is the paper's two-light protocol (§4.1): the D65 metamer, then the metamer with the blue LED,
// each fired on every camera at once; optionally a chart shot first; or a chart-calibration
// series (each LED alone at three intensities, Appendix A).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hardware/camera/camera_rig.h"
#include "hardware/capture/sphere_lights.h"

namespace skin::capture {

struct CaptureStep {
  std::string light;  // the file-name token ("d65m", "d65m-blue", "chart", "W27-50"); unique
  std::string role;   // broadband | blue-mix | chart | calibration
  LightSetting setting;
  std::string prompt;  // shown to the operator before the step (e.g. "hold the chart")
};

struct ExposureLimits {
  double maxClippedFraction = 0.02;  // of pixels with a channel at the top code
  double minP99 = 0.05;              // the 99th percentile of the brightest channel, of full scale
};

struct CapturePreset {
  std::string name = "two-light";
  camera::Trigger trigger = camera::Trigger::Software;  // hardware: the LED controller fires
  int filesPerCamera = 1;                               // 2 for RAW+JPEG
  int settleMs = 50;           // after the light changes, before the shutters open
  double expectedFileMiB = 8;  // per file, for the disk-space check before a session
  ExposureLimits exposure;
  std::vector<CaptureStep> steps;

  // Built-in presets by name: two-light, two-light-chart, chart-calibration.
  static std::vector<std::string> builtInNames();
  static CapturePreset builtIn(const std::string& name);  // throws naming the value and the list
  // A file, or a built-in name. Errors name the file and the key.
  static CapturePreset load(const std::string& fileOrName);
  static CapturePreset fromJson(const nlohmann::json& j, const std::string& source);
  nlohmann::json toJson() const;
  int stepIndex(const std::string& light) const;  // -1 when absent
  // Throws skin::Error "SOURCE: 'key': why", naming the key as the file spells it.
  void check(const std::string& source = "capture preset") const;
  void checkSettings(const std::string& source) const;  // the scalars only (not the steps)
};

}  // namespace skin::capture
