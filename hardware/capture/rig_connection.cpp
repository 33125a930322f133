#include "hardware/capture/rig_connection.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/util/error.h"
#include "core/util/json_io.h"

namespace skin::capture {

std::filesystem::path emulatorAnnouncementPath() {
  if (const char* runtime = std::getenv("XDG_RUNTIME_DIR"); runtime && *runtime)
    return std::filesystem::path(runtime) / "skinstudio" / "camera-emulators.json";
  return std::filesystem::temp_directory_path() / concat("skinstudio-", ::getuid()) /
         "camera-emulators.json";
}

std::optional<EmulatorAnnouncement> runningEmulators() {
  std::error_code ec;
  if (!std::filesystem::exists(emulatorAnnouncementPath(), ec)) return std::nullopt;
  try {
    // A damaged or hostile announcement means no emulators: it is never more than a hint.
    const nlohmann::json j = readJsonFile(emulatorAnnouncementPath());
    const auto pid = jsonInteger<int>(j.at("pid"), "pid", 1);
    if (::kill(pid, 0) != 0) return std::nullopt;  // stale: its process is gone
    return EmulatorAnnouncement{j.at("ports").get<std::vector<std::string>>(), j.value("led", "")};
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

namespace {

std::vector<std::string> splitPorts(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

RigConnection connectRig(RigConnectionOptions options) {
  RigConnection c;
  std::vector<std::string> ports = options.ptpipPorts;
  if (ports.empty()) {
    if (const char* env = std::getenv("SKINSTUDIO_CAMERA_PORTS"); env && *env)
      ports = splitPorts(env);
    else if (auto running = runningEmulators()) {
      ports = running->ports;
      c.ledPort = running->led;
    }
  }
  if (!options.ledPort.empty()) c.ledPort = options.ledPort;
  std::vector<camera::CameraInfo> cameras = camera::detectCameras(ports);
  if (cameras.empty()) {
    if (!options.builtIn)
      fail("no camera found (USB) or configured (PTP/IP ports, $SKINSTUDIO_CAMERA_PORTS)");
    // No hardware configured: the embedded default rig, through the real libgphoto2 path.
    camera::EmulatorRigSpec spec;
    spec.count = options.builtInCount;
    spec.scene = options.builtInScene ? *options.builtInScene : camera::defaultEmulatorScene();
    spec.led = true;
    spec.log = options.rig.log;
    c.builtIn = std::make_unique<camera::EmulatorRig>(spec);
    c.ledPort = c.builtIn->ledDevice();
    c.emulated = true;
    c.fitHint = {{"input_encoding", "linear"}, {"white_level", spec.scene.camera.whiteLevel}};
    if (options.rig.log)
      options.rig.log(concat("no camera found or configured: using the built-in emulated rig (",
                             spec.count,
                             " Canon EOS 800D emulators and the LED controller emulator)"));
    cameras = camera::detectCameras(c.builtIn->ports());
  }
  c.rig = std::make_unique<camera::CameraRig>(options.rig);
  c.rig->open(cameras, options.names);
  return c;
}

}  // namespace skin::capture
