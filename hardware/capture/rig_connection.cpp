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

namespace {

BuiltInRigFactory& builtInFactory() {
  static BuiltInRigFactory factory;
  return factory;
}

// The built-in emulated rig, through the real libgphoto2 path.
std::vector<camera::CameraInfo> startBuiltIn(const RigConnectionOptions& options,
                                             RigConnection& c) {
  if (!builtInFactory())
    fail(
        "the built-in emulated rig is not available in this program (skin_emulators not "
        "registered)");
  BuiltInRigRequest request;
  request.count = options.builtInCount;
  request.scene = options.builtInScene;
  request.log = options.rig.log;
  c.builtIn = builtInFactory()(request);
  c.ledPort = c.builtIn->ledDevice();
  c.emulated = true;
  c.fitHint = {{"input_encoding", "linear"}, {"white_level", c.builtIn->whiteLevel()}};
  return camera::detectCameras(c.builtIn->ports());
}

}  // namespace

void setBuiltInRigFactory(BuiltInRigFactory factory) {
  builtInFactory() = std::move(factory);
}

bool builtInRigAvailable() {
  return static_cast<bool>(builtInFactory());
}

void RigConnectionOptions::check() const {
  if (builtInCount < 1 || builtInCount > 9)
    fail("rig connection: builtInCount = ", builtInCount, " is not in 1..9");
  rig.check();
}

RigConnection connectRig(RigConnectionOptions options) {
  options.check();
  RigConnection c;
  std::vector<camera::CameraInfo> cameras;
  if (options.source == RigSource::Emulated) {
    cameras = startBuiltIn(options, c);
  } else {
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
    cameras = camera::detectCameras(ports);
    if (cameras.empty()) {
      if (options.source == RigSource::Detected || !builtInRigAvailable())
        fail("no camera found (USB) or configured (PTP/IP ports, $SKINSTUDIO_CAMERA_PORTS)");
      cameras = startBuiltIn(options, c);
      c.notice = concat("no camera found or configured: using the built-in emulated rig (",
                        options.builtInCount,
                        " Canon EOS 800D emulators and the LED controller emulator)");
      if (options.rig.log) options.rig.log(c.notice);
    }
  }
  c.rig = std::make_unique<camera::CameraRig>(options.rig);
  c.rig->open(cameras, options.names);
  return c;
}

}  // namespace skin::capture
