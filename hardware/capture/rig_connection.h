#pragma once
// The rig a capture drives (docs/hardware.md): the configured or detected cameras and the LED
// controller, else the built-in emulated rig — nine Canon EOS emulators and the LED controller
// emulator in this process, driven through the same real libgphoto2 and serial paths. The CLI's
// camera and capture commands and the GUI's Capture workspace open it the same way.
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"

namespace skin::capture {

// Where a running `skinstudio camera emulate` announces its ports:
// $XDG_RUNTIME_DIR/skinstudio/camera-emulators.json (else under the temporary folder).
std::filesystem::path emulatorAnnouncementPath();

struct EmulatorAnnouncement {
  std::vector<std::string> ports;
  std::string led;
};
// The announcement of a `camera emulate` whose process is still alive.
std::optional<EmulatorAnnouncement> runningEmulators();

struct RigConnectionOptions {
  // PTP/IP cameras besides USB ones; empty: $SKINSTUDIO_CAMERA_PORTS, else a running
  // `camera emulate`.
  std::vector<std::string> ptpipPorts;
  std::string ledPort;                // empty: the announced one, or the built-in rig's
  bool builtIn = true;                // with no camera found, start the built-in emulated rig
  int builtInCount = 9;               // its cameras
  std::optional<Scene> builtInScene;  // its scene (default: defaultEmulatorScene())
  camera::RigOptions rig;
  camera::CameraNames names;
};

struct RigConnection {
  std::unique_ptr<camera::EmulatorRig> builtIn;  // declared first: destroyed after the rig
  std::unique_ptr<camera::CameraRig> rig;
  std::string ledPort;  // "" when there is no LED controller
  bool emulated = false;
  // How the built-in rig's shots decode for a fit (their encoding and white level), recorded in
  // the session so that its views fit without guessing; null for real cameras.
  nlohmann::json fitHint;
};

// Throws skin::Error naming the camera (or the missing rig when builtIn is off) on failure.
RigConnection connectRig(RigConnectionOptions options);

}  // namespace skin::capture
