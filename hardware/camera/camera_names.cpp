#include <cmath>
#include <cstdlib>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/gphoto.h"

// Camera names (by serial number), detection, and the comparison of written and read-back
// settings.
namespace skin::camera {

using namespace gphoto;

bool settingsMatch(const std::string& wanted, const std::string& readBack) {
  if (wanted == readBack) return true;
  const auto a = settingNumber(wanted), b = settingNumber(readBack);
  return a && b && std::abs(*a - *b) <= 1e-3 * std::max(std::abs(*a), std::abs(*b));
}

std::filesystem::path CameraNames::defaultPath() {
  if (const char* x = std::getenv("XDG_CONFIG_HOME"); x && *x)
    return std::filesystem::path(x) / "skinstudio" / "cameras.json";
  const char* home = std::getenv("HOME");
  return std::filesystem::path(home ? home : ".") / ".config" / "skinstudio" / "cameras.json";
}

CameraNames CameraNames::load(const std::filesystem::path& path) {
  CameraNames n;
  n.path_ = path;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return n;
  const nlohmann::json j = readJsonFile(path);
  interpretJson(path.string(), [&] {
    if (!j.is_object() || j.value("format", "") != "skinstudio-camera-names")
      fail("not a skinstudio camera-names file (format)");
    // Through set(): a name becomes a folder in every session, so it is checked as when it is set.
    for (const auto& [serial, name] : j.at("names").items()) n.set(serial, name.get<std::string>());
  });
  return n;
}

std::string CameraNames::nameOf(const std::string& serial) const {
  auto it = names_.find(serial);
  return it == names_.end() ? serial : it->second;
}

void CameraNames::set(const std::string& serial, const std::string& name) {
  if (serial.empty()) fail("camera name: the serial number is empty");
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
    fail("camera name '", name, "': must be a non-empty file-name part");
  for (const auto& [s, n] : names_)
    if (n == name && s != serial) fail("camera name '", name, "' is already camera ", s);
  names_[serial] = name;
}

void CameraNames::save() const {
  nlohmann::json j = {{"format", "skinstudio-camera-names"}, {"version", 1}, {"names", names_}};
  std::filesystem::create_directories(path_.parent_path());
  writeFileAtomic(path_, jsonText(j, 2) + "\n");
}

nlohmann::json CameraInfo::toJson() const {
  return {
      {"model", model}, {"product", product}, {"port", port}, {"serial", serial}, {"name", name}};
}

std::vector<CameraInfo> detectCameras(const std::vector<std::string>& ptpipPorts) {
  std::vector<CameraInfo> out;
  {
    std::lock_guard lock(gphotoLock());
    lists();
    GPContext* ctx = gp_context_new();
    CameraList* found = nullptr;
    gp_list_new(&found);
    const int n = gp_camera_autodetect(found, ctx);
    for (int i = 0; i < n; ++i) {
      const char *model = nullptr, *port = nullptr;
      gp_list_get_name(found, i, &model);
      gp_list_get_value(found, i, &port);
      if (model && port && std::string(port).rfind("usb:", 0) == 0)
        out.push_back({model, port, {}, {}, {}});
    }
    gp_list_free(found);
    gp_context_unref(ctx);
  }
  for (const auto& port : ptpipPorts) {
    if (port.rfind("ptpip:", 0) != 0)
      fail("camera port '", port, "': expected ptpip:HOST:PORT:PORT");
    out.push_back({"PTP/IP Camera", port, {}, {}, {}});
  }
  return out;
}

}  // namespace skin::camera
