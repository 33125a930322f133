#pragma once
// A whole emulated rig: N PTP/IP cameras on loopback photographing one simulated subject, and
// optionally the LED controller emulator on a pseudo-terminal whose light they see and whose
// camera outputs open their shutters (hardware triggering). `skinstudio camera emulate`, the
// embedded default rig (no hardware configured), the tests and the bench all use it.
#include <atomic>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/sim/scene.h"
#include "hardware/camera/emulated_camera.h"
#include "hardware/camera/emulator_scene.h"
#include "hardware/camera/ptpip_server.h"
#include "hardware/led/pty_emulator.h"

namespace skin::camera {

struct EmulatorRigSpec {
  int count = 9;
  std::uint16_t basePort = 0;  // camera i listens on basePort + i; 0: free ports
  bool canon = true;
  std::string serialPrefix = "EMU800D";  // serials EMU800D0001, EMU800D0002, ...
  Scene scene;                           // subject, rig, camera, effects
  std::map<int, CameraFaults> faults;    // by camera index
  bool led = false;                      // also the LED controller emulator
  std::filesystem::path ledLink;         // its stable path (a symlink), optional
  std::function<void(const std::string&)> log;
  // Throws skin::Error naming the field and the value (count, serialPrefix, faults' cameras).
  void check() const;
};

// The scene the emulators use unless told otherwise: a face, 600×400, noise and clipping.
Scene defaultEmulatorScene();

// Registers the emulated rig (with the LED emulator) as the rig connection's built-in rig
// (capture::setBuiltInRigFactory). The executable and the tests call it once.
void registerEmulatorRig();

class EmulatorRig {
 public:
  explicit EmulatorRig(EmulatorRigSpec spec);
  ~EmulatorRig();
  EmulatorRig(const EmulatorRig&) = delete;
  EmulatorRig& operator=(const EmulatorRig&) = delete;

  int count() const { return static_cast<int>(cameras_.size()); }
  std::vector<std::string> ports() const;  // libgphoto2 port strings, in camera order
  EmulatedCamera& camera(int i) { return *cameras_.at(static_cast<std::size_t>(i)); }
  PtpIpServer& server(int i) { return *servers_.at(static_cast<std::size_t>(i)); }
  EmulatorScene& scene() { return *scene_; }
  // The LED emulator's device path ("" without one).
  std::string ledDevice() const { return led_ ? led_->devicePath() : std::string(); }
  LightWeights light() const;  // what the sphere shows now
  // Without the LED emulator: the light the sphere shows (the D65 metamer preset until set).
  void setLight(const LightWeights& light);

  void unplug(int i) { server(i).stop(); }
  void replug(int i) { server(i).start(); }

 private:
  EmulatorRigSpec spec_;
  std::unique_ptr<EmulatorScene> scene_;
  std::unique_ptr<led::PtyEmulator> led_;
  std::atomic<bool> ledStop_{false};
  std::thread ledThread_;
  mutable std::mutex lightMutex_;
  LightWeights fixedLight_{};
  std::vector<std::unique_ptr<EmulatedCamera>> cameras_;
  std::vector<std::unique_ptr<PtpIpServer>> servers_;
};

}  // namespace skin::camera
