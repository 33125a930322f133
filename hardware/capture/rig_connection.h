#pragma once
// The rig a capture drives (docs/hardware.md): the configured or detected cameras and the LED
// controller, or the built-in emulated rig — nine Canon EOS emulators and the LED controller
// emulator in this process, driven through the same real libgphoto2 and serial paths. The
// emulated rig is a choice the caller makes (RigSource) and, when it stands in for cameras that
// did not answer, one the connection says it made (RigConnection::notice). The emulators live
// in skin_emulators, which production code does not link: the executable and the tests register
// them here (setBuiltInRigFactory). The CLI's camera and capture commands and the GUI's Capture
// workspace open the rig the same way.
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/sim/scene.h"
#include "hardware/camera/camera_rig.h"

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

// The built-in emulated rig as the connection sees it; skin_emulators implements it.
class BuiltInRig {
 public:
  virtual ~BuiltInRig() = default;
  virtual std::vector<std::string> ports() const = 0;  // libgphoto2 port strings
  virtual std::string ledDevice() const = 0;           // the LED emulator's device
  virtual double whiteLevel() const = 0;               // of its linear shots
};
struct BuiltInRigRequest {
  int count = 9;               // cameras
  std::optional<Scene> scene;  // default: the emulators' own scene
  std::function<void(const std::string&)> log;
};
using BuiltInRigFactory = std::function<std::unique_ptr<BuiltInRig>(const BuiltInRigRequest&)>;
// Registered once by the executable and the tests (camera::registerEmulatorRig); without it the
// built-in rig is not available and connectRig says so.
void setBuiltInRigFactory(BuiltInRigFactory factory);
bool builtInRigAvailable();

enum class RigSource {
  Detected,            // the detected or configured cameras; none is an error
  DetectedOrEmulated,  // those, else the built-in emulated rig (RigConnection::notice says so)
  Emulated,            // the built-in emulated rig, without looking for cameras
};

struct RigConnectionOptions {
  // PTP/IP cameras besides USB ones; empty: $SKINSTUDIO_CAMERA_PORTS, else a running
  // `camera emulate`.
  std::vector<std::string> ptpipPorts;
  std::string ledPort;  // empty: the announced one, or the built-in rig's
  RigSource source = RigSource::DetectedOrEmulated;
  int builtInCount = 9;               // the built-in rig's cameras, 1..9
  std::optional<Scene> builtInScene;  // its scene (default: the emulators' own)
  camera::RigOptions rig;
  camera::CameraNames names;
  // Throws skin::Error naming the field and the value (builtInCount, the rig's options).
  void check() const;
};

struct RigConnection {
  std::unique_ptr<BuiltInRig> builtIn;  // declared first: destroyed after the rig
  std::unique_ptr<camera::CameraRig> rig;
  std::string ledPort;  // "" when there is no LED controller
  bool emulated = false;
  // Why the built-in rig is in use when it was not asked for ("no camera answered: …"); empty
  // otherwise. The CLI prints it on stderr, the Capture workspace shows it.
  std::string notice;
  // How the built-in rig's shots decode for a fit (their encoding and white level), recorded in
  // the session so that its views fit without guessing; null for real cameras.
  nlohmann::json fitHint;
};

// Throws skin::Error naming the camera (or the missing rig) on failure.
RigConnection connectRig(RigConnectionOptions options);

}  // namespace skin::capture
