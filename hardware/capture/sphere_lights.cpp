#include "hardware/capture/sphere_lights.h"

#include <cstdio>
#include <sstream>

#include "core/util/error.h"
#include "hardware/led/led_controller.h"
#include "hardware/led/sphere_presets.h"
#include "hardware/runtime_info.h"

namespace skin::capture {

namespace {
// A third stored preset carries explicit weights for the hardware trigger's sequence.
constexpr int kPresetExplicit = 3;
}  // namespace

std::string LightSetting::describe() const {
  if (!preset.empty()) return preset;
  std::ostringstream o;
  for (const auto& [name, w] : weights) o << (o.tellp() > 0 ? "," : "") << name << "=" << w;
  return o.str();
}

SphereLights::SphereLights(const std::string& port, const RigProfile& rig) : port_(port) {
  if (port.empty())
    fail("no LED controller: give its port (the capture protocol needs the sphere)");
  hardware::ensureQtApplication();
  controller_ = std::make_unique<led::LedController>();
  controller_->open(port);
  const led::SpherePresets p = led::spherePresets(rig);
  controller_->definePreset(led::kPresetD65Metamer, p.d65m);
  controller_->definePreset(led::kPresetD65MetamerBlue, p.d65mBlue);
}

SphereLights::~SphereLights() {
  try {
    controller_->off();
  } catch (const std::exception&) {
  }
}

int SphereLights::presetFor(const LightSetting& light) {
  if (!light.preset.empty()) return led::presetNumber(light.preset);
  controller_->definePreset(kPresetExplicit, light.weights);
  return kPresetExplicit;
}

void SphereLights::show(const LightSetting& light) {
  if (light.preset == "off") return off();
  controller_->recallPreset(presetFor(light));
}

void SphereLights::off() {
  controller_->off();
}

std::vector<double> SphereLights::fire(const LightSetting& light, int cameras, int settleMs) {
  if (cameras < 1 || cameras > led::kCameraOutputs)
    fail("hardware trigger: ", cameras, " cameras but the LED controller on ", port_, " has ",
         led::kCameraOutputs, " camera outputs");
  const unsigned mask = (1u << cameras) - 1u;
  char step[96];
  std::snprintf(step, sizeof step, "%d:settle=%d:fire=%X:hold=300", presetFor(light), settleMs,
                mask);
  controller_->defineSequence({step});
  controller_->takeEvents();
  controller_->run();
  const auto done = controller_->waitForEvent(std::vector<std::string>{"DONE", "ABORTED"}, 10000);
  if (!done || done->name != "DONE") {
    try {
      controller_->request("ABORT");
    } catch (const Error&) {
    }
    fail("LED controller on ", port_, ": the firing sequence did not finish");
  }
  std::vector<double> xsync(static_cast<std::size_t>(cameras), -1.0);
  double shot = 0;
  const auto events = controller_->takeEvents();
  for (const auto& e : events)
    if (e.name == "SHOT") shot = std::stod(e.fields.at("t")) * 1e-6;
  for (const auto& e : events)
    if (e.name == "XSYNC") {
      const int k = std::stoi(e.fields.at("cam"));
      if (k >= 0 && k < cameras)
        xsync[static_cast<std::size_t>(k)] = std::stod(e.fields.at("t")) * 1e-6 - shot;
    }
  return xsync;
}

nlohmann::json SphereLights::status() {
  return controller_->status().toJson();
}

}  // namespace skin::capture
