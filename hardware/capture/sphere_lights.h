#pragma once
// The LED sphere during a capture (paper §4.1): the controller with the rig profile's two capture
// presets stored (the D65 metamer, and the same with the blue LED), lights set per protocol step,
// the hardware trigger through the controller's sequence engine, and the lights switched off
// whatever happens. Made, used and destroyed on one thread (the CLI's, or one GUI job's): the
// controller's serial port belongs to the thread that opened it.
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rig/rig_profile.h"

namespace skin::led {
class LedController;
}

namespace skin::capture {

// What a protocol step shows: a stored preset ("d65m", "d65m-blue") or explicit LED weights
// (chart-calibration series), or nothing ("off").
struct LightSetting {
  std::string preset;                     // "d65m" | "d65m-blue" | "off" | "" (weights)
  std::map<std::string, double> weights;  // LED name → weight in [0, 1], when preset is ""
  std::string describe() const;
};

class SphereLights {
 public:
  // Opens the controller on `port` (see LedController::open) and stores the rig's presets.
  // Throws skin::Error naming the port.
  SphereLights(const std::string& port, const RigProfile& rig);
  ~SphereLights();  // switches the lights off (errors ignored: the controller's watchdog remains)
  SphereLights(const SphereLights&) = delete;
  SphereLights& operator=(const SphereLights&) = delete;

  const std::string& port() const { return port_; }
  void show(const LightSetting& light);
  void off();
  // Hardware trigger: the controller shows `light`, waits `settleMs`, fires the first `cameras`
  // camera outputs and holds; returns each camera's X-sync time after the shot in seconds
  // (negative: not reported). Throws if the sequence does not finish.
  std::vector<double> fire(const LightSetting& light, int cameras, int settleMs = 50);
  nlohmann::json status();  // the controller's state (LedState::toJson)

 private:
  int presetFor(const LightSetting& light);
  std::string port_;
  std::unique_ptr<led::LedController> controller_;
};

}  // namespace skin::capture
