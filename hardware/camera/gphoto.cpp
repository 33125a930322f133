#include "hardware/camera/gphoto.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <gphoto2/gphoto2-port-version.h>
#include <gphoto2/gphoto2-version.h>
#include <unistd.h>

#include <charconv>
#include <filesystem>
#include <sstream>

namespace skin::camera::gphoto {

std::mutex& gphotoLock() {
  static std::mutex m;
  return m;
}

namespace {

// The modules the rig uses stay loaded for the life of the process: ltdl otherwise loads and
// unloads ptp2 and the I/O module at every camera init and exit (more ltdl churn, and leak
// reports from sanitizers that cannot name an unloaded module).
void pinModules() {
  Dl_info self{};
  if (!::dladdr(reinterpret_cast<void*>(&gp_port_new), &self) || !self.dli_fname) return;
  const std::filesystem::path libdir = std::filesystem::path(self.dli_fname).parent_path();
  const char** port = gp_port_library_version(GP_VERSION_SHORT);
  const char** lib = gp_library_version(GP_VERSION_SHORT);
  if (!port || !port[0] || !lib || !lib[0]) return;
  for (const auto& module : {libdir / "libgphoto2_port" / port[0] / "usb1.so",
                             libdir / "libgphoto2_port" / port[0] / "ptpip.so",
                             libdir / "libgphoto2" / lib[0] / "ptp2.so"})
    ::dlopen(module.c_str(), RTLD_NOW | RTLD_NODELETE);
}

}  // namespace

Lists& lists() {
  static Lists l;
  if (!l.abilities) {
    pinModules();
    GPContext* ctx = gp_context_new();
    gp_abilities_list_new(&l.abilities);
    gp_abilities_list_load(l.abilities, ctx);
    gp_port_info_list_new(&l.ports);
    gp_port_info_list_load(l.ports);
    gp_context_unref(ctx);
  }
  return l;
}

// A fresh port list (a replugged USB camera has a new path). The old list is kept: cameras
// opened from it may still refer to its entries.
void reloadPorts() {
  Lists& l = lists();
  GPPortInfoList* fresh = nullptr;
  gp_port_info_list_new(&fresh);
  gp_port_info_list_load(fresh);
  l.ports = fresh;
}

std::string gpError(int code) {
  return gp_result_as_string(code);
}

// libgphoto2 2.5.30's PTP/IP exit closes descriptor 0, a field it never opened (seen here: one
// camera's gp_camera_exit per process). Descriptor 0 then goes to the next socket or file the
// process opens, and a later exit closes that. So 0 is kept on /dev/null, restored right after
// every init/exit/unref (under the global lock): the stray close only ever hits it.
void restoreStandardInput() {
  if (::fcntl(0, F_GETFD) != -1) return;
  const int fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  if (fd > 0) ::close(fd);  // another thread took 0 meanwhile: it is theirs
}

namespace {

bool linkFailure(int code, bool unspecifiedIsLink) {
  return (unspecifiedIsLink && code == GP_ERROR) || code == GP_ERROR_IO ||
         code == GP_ERROR_TIMEOUT ||
         (code <= GP_ERROR_IO_SUPPORTED_SERIAL && code >= GP_ERROR_IO_USB_CLAIM) ||
         code == GP_ERROR_CAMERA_ERROR;
}

}  // namespace

void check(int code, const std::string& what, bool unspecifiedIsLink) {
  if (code >= GP_OK) return;
  if (linkFailure(code, unspecifiedIsLink)) throw LinkError(concat(what, ": ", gpError(code)));
  fail(what, ": ", gpError(code));
}

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string serialFromSummary(const std::string& summary) {
  std::istringstream in(summary);
  for (std::string line; std::getline(in, line);) {
    const auto at = line.find("Serial Number:");
    if (at == std::string::npos) continue;
    std::string s = line.substr(at + 14);
    s.erase(0, s.find_first_not_of(" \t"));
    s.erase(s.find_last_not_of(" \t\r") + 1);
    return s;
  }
  return {};
}

std::string widgetText(CameraWidget* w) {
  CameraWidgetType type;
  gp_widget_get_type(w, &type);
  switch (type) {
    case GP_WIDGET_TEXT:
    case GP_WIDGET_RADIO:
    case GP_WIDGET_MENU: {
      const char* v = nullptr;
      gp_widget_get_value(w, &v);
      return v ? v : "";
    }
    case GP_WIDGET_TOGGLE:
    case GP_WIDGET_DATE: {
      int v = 0;
      gp_widget_get_value(w, &v);
      return std::to_string(v);
    }
    case GP_WIDGET_RANGE: {
      float v = 0;
      gp_widget_get_value(w, &v);
      std::ostringstream o;
      o << v;
      return o.str();
    }
    default:
      return {};
  }
}

void collectNames(CameraWidget* w, const std::string& prefix, std::vector<std::string>& out) {
  const char* name = nullptr;
  gp_widget_get_name(w, &name);
  const std::string path = prefix + "/" + (name ? name : "");
  const int n = gp_widget_count_children(w);
  if (n <= 0) {
    out.push_back(path);
    return;
  }
  for (int i = 0; i < n; ++i) {
    CameraWidget* child = nullptr;
    if (gp_widget_get_child(w, i, &child) == GP_OK) collectNames(child, path, out);
  }
}

std::optional<double> settingNumber(std::string v) {
  if (v.rfind("f/", 0) == 0) v = v.substr(2);
  if (!v.empty() && v.back() == 's') v.pop_back();
  // "5.6", "30" or a fraction "1/125" (locale-independent, never throws).
  const char* end = v.data() + v.size();
  double a = 0;
  const auto [p, ec] = std::from_chars(v.data(), end, a);
  if (v.empty() || ec != std::errc()) return std::nullopt;
  if (p == end) return a;
  if (*p != '/') return std::nullopt;
  double b = 0;
  const auto [q, ec2] = std::from_chars(p + 1, end, b);
  if (ec2 != std::errc() || q != end || b == 0) return std::nullopt;
  return a / b;
}

}  // namespace skin::camera::gphoto
