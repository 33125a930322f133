#include "hardware/camera/camera_rig.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <gphoto2/gphoto2-port-version.h>
#include <gphoto2/gphoto2-version.h>
#include <gphoto2/gphoto2.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <future>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin::camera {
namespace {

using Clock = std::chrono::steady_clock;

// libltdl (camlib loading), camera init/exit and gp_settings are not thread-safe in 2.5.30
// (docs/hardware.md §1.2): everything that touches them holds this lock.
std::mutex& gphotoLock() {
  static std::mutex m;
  return m;
}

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

// The abilities and port lists, loaded once (under the lock).
struct Lists {
  CameraAbilitiesList* abilities = nullptr;
  GPPortInfoList* ports = nullptr;
};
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

// A failure of the link rather than of the request: the camera is reconnected after it.
class LinkError : public Error {
 public:
  using Error::Error;
};

bool linkFailure(int code, bool unspecifiedIsLink) {
  return (unspecifiedIsLink && code == GP_ERROR) || code == GP_ERROR_IO ||
         code == GP_ERROR_TIMEOUT ||
         (code <= GP_ERROR_IO_SUPPORTED_SERIAL && code >= GP_ERROR_IO_USB_CLAIM) ||
         code == GP_ERROR_CAMERA_ERROR;
}

// `unspecifiedIsLink`: ptp2 reports a lost PTP/IP link while polling events as GP_ERROR, but
// also ordinary PTP refusals (a full card at the trigger): only the event polls count it.
void check(int code, const std::string& what, bool unspecifiedIsLink = false) {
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

// "1/125" and "0.0080s", "f/5.6" and "5.6": the same setting written two ways.
std::optional<double> settingNumber(std::string v) {
  if (v.rfind("f/", 0) == 0) v = v.substr(2);
  if (!v.empty() && v.back() == 's') v.pop_back();
  try {
    std::size_t used = 0;
    const double a = std::stod(v, &used);
    if (used == v.size()) return a;
    if (v[used] == '/') {
      const std::string rest = v.substr(used + 1);
      std::size_t used2 = 0;
      const double b = std::stod(rest, &used2);
      if (used2 == rest.size() && b != 0) return a / b;
    }
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace

// Where the open cameras are, so that a USB camera found again after a replug (at a new bus
// address) is not confused with another camera's port.
struct PortRegistry {
  std::mutex mutex;
  std::set<std::string> ports;
  bool move(const std::string& from, const std::string& to) {
    std::lock_guard lock(mutex);
    if (ports.count(to)) return false;
    ports.erase(from);
    ports.insert(to);
    return true;
  }
};

bool settingsMatch(const std::string& wanted, const std::string& readBack) {
  if (wanted == readBack) return true;
  const auto a = settingNumber(wanted), b = settingNumber(readBack);
  return a && b && std::abs(*a - *b) <= 1e-3 * std::max(std::abs(*a), std::abs(*b));
}

// ---- camera names ----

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

// ---- the per-camera worker ----

class CameraRig::Worker {
 public:
  Worker(CameraInfo info, const RigOptions& options, PortRegistry& ports)
      : info_(std::move(info)), options_(options), ports_(ports) {
    context_ = gp_context_new();
    gp_context_set_cancel_func(
        context_,
        [](GPContext*, void* self) {
          return static_cast<Worker*>(self)->cancel_.load() ? GP_CONTEXT_FEEDBACK_CANCEL
                                                            : GP_CONTEXT_FEEDBACK_OK;
        },
        this);
    thread_ = std::thread([this] { loop(); });
  }
  // Drops queued work (reconnects included) and queues the camera's exit; the destructor then
  // waits for it. A hung call is waited for: libgphoto2's own I/O timeouts end it.
  void beginShutdown() {
    cancel_ = true;
    {
      std::lock_guard lock(mutex_);
      jobs_.clear();
      jobs_.push_back([this] { closeCamera(); });
      stopping_ = true;
    }
    wake_.notify_all();
  }
  ~Worker() {
    beginShutdown();
    thread_.join();
    gp_context_unref(context_);
  }

  CameraInfo& info() { return info_; }
  CameraHealth health() const {
    std::lock_guard lock(mutex_);
    return {info_.name, info_.serial, info_.port, state_, reconnects_, lastError_};
  }

  // Runs fn on the camera's thread.
  template <class F>
  auto submit(F fn) -> std::future<decltype(fn())> {
    using R = decltype(fn());
    auto task = std::make_shared<std::packaged_task<R()>>(std::move(fn));
    auto future = task->get_future();
    {
      std::lock_guard lock(mutex_);
      jobs_.push_back([task] { (*task)(); });
    }
    wake_.notify_all();
    return future;
  }

  // Waits for a submitted call with the watchdog: too long, and the camera is marked hung, the
  // operator is told, and a reconnect is queued behind the hung call.
  template <class R>
  R await(std::future<R>& f, double timeoutS, const std::string& what) {
    if (f.wait_for(std::chrono::duration<double>(timeoutS)) != std::future_status::ready) {
      const std::string message =
          concat("camera ", info_.name, " (", info_.port, "): no answer to ", what, " within ",
                 timeoutS, " s (watchdog); reconnecting");
      markFailed(message, "hung");
      cancel_ = true;  // the hung call gives up when it can; a download removes its temporary
      submit([this] { reconnect(); });
      fail(message);
    }
    try {
      return f.get();
    } catch (const LinkError& e) {
      markFailed(e.what(), "failed");
      submit([this] { reconnect(); });
      throw;
    }
  }

  // Calls on the worker thread.
  void openCamera() {
    std::lock_guard global(gphotoLock());
    Lists& l = lists();
    CameraAbilities abilities;
    const int m = gp_abilities_list_lookup_model(l.abilities, info_.model.c_str());
    if (m < GP_OK) fail(label("open"), ": libgphoto2 does not know the model '", info_.model, "'");
    gp_abilities_list_get_abilities(l.abilities, m, &abilities);
    // For PTP/IP the lookup creates the port entry (the list has only a ^ptpip: pattern).
    const int p = gp_port_info_list_lookup_path(l.ports, info_.port.c_str());
    if (p < GP_OK) fail(label("open"), ": no such port (a USB camera gets a new one on replug)");
    GPPortInfo portInfo;
    gp_port_info_list_get_info(l.ports, p, &portInfo);
    Camera* camera = nullptr;
    check(gp_camera_new(&camera), label("gp_camera_new"));
    gp_camera_set_abilities(camera, abilities);
    gp_camera_set_port_info(camera, portInfo);  // both before init: else it takes the first
    const int r = gp_camera_init(camera, context_);
    restoreStandardInput();
    if (r < GP_OK) {
      gp_camera_unref(camera);
      restoreStandardInput();
      fail(label("open"), ": ", gpError(r));
    }
    camera_ = camera;  // only a camera that is open
  }
  void closeCamera() {
    if (!camera_) return;
    std::lock_guard global(gphotoLock());
    gp_camera_exit(camera_, context_);
    gp_camera_unref(camera_);
    restoreStandardInput();
    camera_ = nullptr;
  }
  // A USB camera comes back at a new bus address after a replug: found again by its serial.
  bool refindUsb() {
    if (info_.port.rfind("usb:", 0) != 0 || info_.serial.empty()) return false;
    std::vector<std::string> candidates;
    {
      std::lock_guard global(gphotoLock());
      reloadPorts();
      CameraList* found = nullptr;
      gp_list_new(&found);
      const int n = gp_camera_autodetect(found, context_);
      for (int i = 0; i < n; ++i) {
        const char *model = nullptr, *port = nullptr;
        gp_list_get_name(found, i, &model);
        gp_list_get_value(found, i, &port);
        if (model && port && info_.model == model && info_.port != port) candidates.push_back(port);
      }
      gp_list_free(found);
    }
    const std::string old = info_.port;
    for (const std::string& port : candidates) {
      if (!ports_.move(old, port)) continue;  // another camera of the rig is there
      setPort(port);
      try {
        openCamera();
        if (readSerial() == info_.serial) {
          note(concat("camera ", info_.name, ": found again at ", port));
          return true;
        }
      } catch (const Error&) {
      }
      closeCamera();
      ports_.move(port, old);
      setPort(old);
    }
    return false;
  }
  void setPort(const std::string& port) {
    std::lock_guard lock(mutex_);
    info_.port = port;
  }

  void reconnect() {
    closeCamera();
    cancel_ = false;  // a watchdog's cancel was for the hung call, not for this
    try {
      try {
        openCamera();
      } catch (const Error&) {
        if (!refindUsb()) throw;
      }
      {
        std::lock_guard lock(mutex_);
        ++reconnects_;
        state_ = "reconnected";
      }
      note(concat("camera ", info_.name, ": reconnected"));
    } catch (const Error& e) {
      {
        std::lock_guard lock(mutex_);
        state_ = "failed";
        lastError_ = e.what();
      }
      note(concat("camera ", info_.name, ": reconnect failed: ", e.what()));
    }
  }
  std::string readProduct() {
    CameraWidget* w = nullptr;
    if (gp_camera_get_single_config(camera_, "cameramodel", &w, context_) < GP_OK) return {};
    std::string v = widgetText(w);
    gp_widget_free(w);
    return v;
  }
  std::string readSerial() {
    requireOpen();
    // The config's serial number is DeviceInfo's, cached by ptp2: no I/O for a generic camera.
    for (const char* key : {"serialnumber", "eosserialnumber"}) {
      CameraWidget* w = nullptr;
      if (gp_camera_get_single_config(camera_, key, &w, context_) < GP_OK) continue;
      std::string v = widgetText(w);
      gp_widget_free(w);
      if (!v.empty() && v != "None") return v;
    }
    CameraText text;
    check(gp_camera_get_summary(camera_, &text, context_), label("summary"));
    return serialFromSummary(text.text);
  }

  std::string getSetting(const std::string& key) {
    requireOpen();
    CameraWidget* w = nullptr;
    check(gp_camera_get_single_config(camera_, key.c_str(), &w, context_),
          label(concat("setting '", key, "'")));
    std::string v = widgetText(w);
    gp_widget_free(w);
    return v;
  }
  void putSetting(const std::string& key, const std::string& value) {
    requireOpen();
    CameraWidget* w = nullptr;
    check(gp_camera_get_single_config(camera_, key.c_str(), &w, context_),
          label(concat("setting '", key, "'")));
    CameraWidgetType type;
    gp_widget_get_type(w, &type);
    int r = GP_OK;
    try {
      switch (type) {
        case GP_WIDGET_TEXT:
        case GP_WIDGET_RADIO:
        case GP_WIDGET_MENU: {
          if (type != GP_WIDGET_TEXT) {
            bool listed = false;
            std::string choices;
            for (int i = 0; i < gp_widget_count_choices(w); ++i) {
              const char* c = nullptr;
              gp_widget_get_choice(w, i, &c);
              listed = listed || (c && value == c);
              choices += concat(i ? ", " : "", c ? c : "");
            }
            if (!listed)
              fail(label(concat("setting '", key, "'")), ": '", value, "' is not one of ", choices);
          }
          r = gp_widget_set_value(w, value.c_str());
          break;
        }
        case GP_WIDGET_TOGGLE:
        case GP_WIDGET_DATE: {
          int v = std::stoi(value);
          r = gp_widget_set_value(w, &v);
          break;
        }
        case GP_WIDGET_RANGE: {
          float v = std::stof(value);
          r = gp_widget_set_value(w, &v);
          break;
        }
        default:
          fail(label(concat("setting '", key, "'")), ": not a value widget");
      }
    } catch (const std::logic_error&) {
      gp_widget_free(w);
      fail(label(concat("setting '", key, "'")), ": '", value, "' is not a number");
    } catch (...) {
      gp_widget_free(w);
      throw;
    }
    if (r >= GP_OK) {
      // capturetarget writes the process-global gp_settings file (§1.4): under the lock.
      std::unique_lock global(gphotoLock(), std::defer_lock);
      if (key == "capturetarget") global.lock();
      r = gp_camera_set_single_config(camera_, key.c_str(), w, context_);
    }
    gp_widget_free(w);
    check(r, label(concat("setting '", key, "' to '", value, "'")));
  }
  std::vector<std::string> listSettings() {
    requireOpen();
    CameraWidget* root = nullptr;
    check(gp_camera_get_config(camera_, &root, context_), label("config"));
    std::vector<std::string> out;
    collectNames(root, "", out);
    gp_widget_free(root);
    return out;
  }

  // Drains pending events so that a shot's FILE_ADDED is its own.
  void drainEvents() {
    requireOpen();
    for (int i = 0; i < 50; ++i) {
      CameraEventType type;
      void* data = nullptr;
      check(gp_camera_wait_for_event(camera_, 10, &type, &data, context_), label("events"), true);
      std::free(data);
      if (type == GP_EVENT_TIMEOUT) return;
    }
  }
  void trigger() {
    requireOpen();
    check(gp_camera_trigger_capture(camera_, context_), label("trigger"));
  }
  // The files a shot adds, waited for by events.
  std::vector<CameraFilePath> waitForFiles(int count, double timeoutS) {
    requireOpen();
    std::vector<CameraFilePath> files;
    const auto t0 = Clock::now();
    while (static_cast<int>(files.size()) < count) {
      if (secondsSince(t0) > timeoutS)
        fail(label("waiting for files"), ": ", files.size(), " of ", count, " arrived within ",
             timeoutS, " s");
      if (cancel_) throw Cancelled();
      CameraEventType type;
      void* data = nullptr;
      check(gp_camera_wait_for_event(camera_, 100, &type, &data, context_), label("events"), true);
      if (type == GP_EVENT_FILE_ADDED && data) files.push_back(*static_cast<CameraFilePath*>(data));
      std::free(data);
    }
    return files;
  }
  DownloadedFile download(const CameraFilePath& file, const std::filesystem::path& target,
                          bool keep, const std::function<void(std::size_t)>& progress) {
    requireOpen();
    const auto t0 = Clock::now();
    const std::string folder = file.folder, name = file.name;
    DownloadedFile out;
    out.cameraPath = folder + (folder.size() > 1 ? "/" : "") + name;
    out.path = target;
    std::error_code ec;
    if (std::filesystem::exists(target, ec))
      fail(target.string(), ": exists (captures are never overwritten)");
    const std::filesystem::path tmp = temporarySiblingPath(target);
    Sha256 hash;
    try {
      std::ofstream f(tmp, std::ios::binary);
      if (!f) fail(target.string(), ": cannot create a temporary file");
      if (folder.rfind("/store_", 0) == 0) {
        // On the card: chunked reads, progress and cancel between chunks (§1.3).
        CameraFileInfo info;
        check(gp_camera_file_get_info(camera_, folder.c_str(), name.c_str(), &info, context_),
              label(concat("file info ", out.cameraPath)));
        const std::uint64_t size = (info.file.fields & GP_FILE_INFO_SIZE) ? info.file.size : 0;
        std::vector<char> buffer(options_.chunkBytes);
        std::uint64_t offset = 0;
        for (;;) {
          if (cancel_) throw Cancelled();
          std::uint64_t n = buffer.size();
          check(gp_camera_file_read(camera_, folder.c_str(), name.c_str(), GP_FILE_TYPE_NORMAL,
                                    offset, buffer.data(), &n, context_),
                label(concat("reading ", out.cameraPath, " at ", offset)));
          if (n == 0) break;
          f.write(buffer.data(), static_cast<std::streamsize>(n));
          hash.update(buffer.data(), n);
          offset += n;
          if (progress) progress(n);
          if (size > 0 && offset >= size) break;
        }
        if (size > 0 && offset != size)
          fail(label(concat("download ", out.cameraPath)), ": ", offset, " of ", size, " bytes");
        out.bytes = offset;
      } else {
        // Canon capture to the PC (SDRAM): libgphoto2 already fetched it into its cache.
        CameraFile* cf = nullptr;
        gp_file_new(&cf);
        const int r = gp_camera_file_get(camera_, folder.c_str(), name.c_str(), GP_FILE_TYPE_NORMAL,
                                         cf, context_);
        if (r < GP_OK) {
          gp_file_unref(cf);
          check(r, label(concat("download ", out.cameraPath)));
        }
        const char* data = nullptr;
        unsigned long size = 0;
        gp_file_get_data_and_size(cf, &data, &size);
        f.write(data, static_cast<std::streamsize>(size));
        hash.update(data, size);
        out.bytes = size;
        if (progress) progress(size);
        gp_file_unref(cf);
      }
      f.flush();
      if (!f) fail(target.string(), ": write failed");
      f.close();
      // On the disk before it has its name; the name never replaces an existing file.
      if (const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC); fd >= 0) {
        ::fsync(fd);
        ::close(fd);
      }
      if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), RENAME_NOREPLACE) != 0)
        fail(target.string(), ": ",
             errno == EEXIST ? "exists (captures are never overwritten)" : std::strerror(errno));
    } catch (...) {
      std::filesystem::remove(tmp, ec);
      throw;
    }
    out.sha256 = hash.hexDigest();
    out.seconds = secondsSince(t0);
    // The file is safe on disk: a failed delete from the card is only a warning.
    if (!keep && folder.rfind("/store_", 0) == 0) {
      const int r = gp_camera_file_delete(camera_, folder.c_str(), name.c_str(), context_);
      if (r < GP_OK)
        note(label(concat("could not delete ", out.cameraPath, " from the card: ", gpError(r))));
    }
    return out;
  }
  std::string preview() {
    requireOpen();
    CameraFile* cf = nullptr;
    gp_file_new(&cf);
    const int r = gp_camera_capture_preview(camera_, cf, context_);
    if (r < GP_OK) {
      gp_file_unref(cf);
      check(r, label("live view"));
    }
    const char* data = nullptr;
    unsigned long size = 0;
    gp_file_get_data_and_size(cf, &data, &size);
    std::string bytes(data, size);
    gp_file_unref(cf);
    return bytes;
  }

  void setCancel(bool on) { cancel_ = on; }
  void markOk() {
    std::lock_guard lock(mutex_);
    if (state_ != "hung") state_ = "ok";
  }

 private:
  std::string label(const std::string& what) const {
    return concat("camera ", info_.name.empty() ? info_.port : info_.name, ": ", what);
  }
  // A camera lost earlier (unplugged, hung) is reconnected on its next use.
  void requireOpen() {
    if (camera_) return;
    reconnect();
    if (!camera_) throw LinkError(label(concat("not connected (", health().lastError, ")")));
  }
  void note(const std::string& s) const {
    if (options_.log) options_.log(s);
  }
  void markFailed(const std::string& message, const char* state) {
    {
      std::lock_guard lock(mutex_);
      state_ = state;
      lastError_ = message;
    }
    note(message);
  }
  void loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;
      auto job = std::move(jobs_.front());
      jobs_.pop_front();
      lock.unlock();
      job();
      lock.lock();
    }
  }

  CameraInfo info_;  // port: written on this worker's thread under mutex_ (refindUsb)
  const RigOptions& options_;
  PortRegistry& ports_;
  Camera* camera_ = nullptr;
  GPContext* context_ = nullptr;
  std::atomic<bool> cancel_{false};
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
  std::string state_ = "ok", lastError_;
  int reconnects_ = 0;
  std::thread thread_;
};

// ---- the rig ----

bool CaptureReport::complete() const {
  return std::all_of(cameras.begin(), cameras.end(),
                     [](const CameraCapture& c) { return c.error.empty(); });
}

nlohmann::json CaptureReport::toJson() const {
  nlohmann::json cams = nlohmann::json::array();
  for (const auto& c : cameras) {
    nlohmann::json files = nlohmann::json::array();
    for (const auto& f : c.files)
      files.push_back({{"camera_path", f.cameraPath},
                       {"file", f.path.filename().string()},
                       {"bytes", f.bytes},
                       {"sha256", f.sha256},
                       {"seconds", f.seconds}});
    nlohmann::json e = {{"camera", c.camera}, {"serial", c.serial}, {"files", files}};
    if (trigger == "software") {
      e["trigger_start_s"] = c.triggerStartS;
      e["trigger_end_s"] = c.triggerEndS;
    } else if (c.shutterS >= 0) {
      e["xsync_s"] = c.shutterS;
    }
    if (!c.error.empty()) e["error"] = c.error;
    cams.push_back(e);
  }
  return {{"trigger", trigger},
          {"cameras", cams},
          {"spread_s", spreadS},
          {"seconds", seconds},
          {"complete", complete()}};
}

CameraRig::CameraRig(RigOptions options) : options_(std::move(options)) {
  if (options_.captureTarget != "card" && options_.captureTarget != "sdram")
    fail("capture target '", options_.captureTarget, "': expected card or sdram");
}

CameraRig::~CameraRig() {
  // Every camera is told first, so their exits overlap; then each is joined.
  for (auto& w : workers_) w->beginShutdown();
  workers_.clear();
}

void CameraRig::open(std::vector<CameraInfo> cameras, const CameraNames& names) {
  // libgphoto2's PTP/IP writes to a socket the camera may have closed: an error, not a signal.
  std::signal(SIGPIPE, SIG_IGN);
  {
    std::lock_guard lock(gphotoLock());
    restoreStandardInput();
  }
  {
    // Process-global, read by ptp2 at every Canon trigger: set once, before the workers (§1.4).
    std::lock_guard lock(gphotoLock());
    lists();
    gp_setting_set(const_cast<char*>("ptp2"), const_cast<char*>("capturetarget"),
                   const_cast<char*>(options_.captureTarget.c_str()));
  }
  workers_.clear();
  info_.clear();
  ports_ = std::make_unique<PortRegistry>();
  for (auto& c : cameras) {
    ports_->ports.insert(c.port);
    workers_.push_back(std::make_unique<Worker>(c, options_, *ports_));
  }
  std::vector<std::future<std::pair<std::string, std::string>>> opened;
  for (auto& w : workers_)
    opened.push_back(w->submit([wp = w.get()] {
      wp->openCamera();
      return std::make_pair(wp->readSerial(), wp->readProduct());
    }));
  std::string errors;
  for (std::size_t i = 0; i < workers_.size(); ++i) {
    try {
      Worker& w = *workers_[i];
      std::tie(w.info().serial, w.info().product) =
          w.await(opened[i], options_.callTimeoutS, "open");
      if (w.info().serial.empty()) w.info().serial = w.info().port;
      w.info().name = names.nameOf(w.info().serial);
    } catch (const Error& e) {
      errors += concat(errors.empty() ? "" : "; ", e.what());
    }
  }
  if (!errors.empty()) {
    workers_.clear();
    fail(errors);
  }
  std::set<std::string> serials;
  for (auto& w : workers_) {
    if (!serials.insert(w->info().serial).second) {
      const std::string serial = w->info().serial;
      workers_.clear();
      info_.clear();
      fail("two cameras report the serial number ", serial, ": cameras are told apart by serial");
    }
    info_.push_back(w->info());
  }
  // File names start with the camera's name: two cameras must not share one.
  std::set<std::string> used;
  for (const auto& c : info_)
    if (!used.insert(c.name).second) {
      const std::string name = c.name;
      workers_.clear();
      info_.clear();
      fail("two cameras are named '", name, "': rename one (skinstudio camera name SERIAL NAME)");
    }
}

int CameraRig::indexOf(const std::string& nameOrSerial) const {
  std::string known;
  for (std::size_t i = 0; i < info_.size(); ++i) {
    if (info_[i].name == nameOrSerial || info_[i].serial == nameOrSerial)
      return static_cast<int>(i);
    known += concat(i ? ", " : "", info_[i].name);
  }
  fail("no camera '", nameOrSerial, "' (cameras: ", known.empty() ? "none" : known, ")");
}

std::vector<SettingCheck> CameraRig::configure(
    const std::vector<std::pair<std::string, std::string>>& settings) {
  for (auto& w : workers_) w->setCancel(false);  // a cancelled capture's flag is not for this
  std::vector<SettingCheck> out;
  for (const auto& [key, value] : settings) {
    if (key == "capturetarget") {
      const char* target = value == "Memory card"    ? "card"
                           : value == "Internal RAM" ? "sdram"
                                                     : nullptr;
      if (!target) fail("capturetarget '", value, "': expected 'Memory card' or 'Internal RAM'");
      std::lock_guard lock(gphotoLock());
      gp_setting_set(const_cast<char*>("ptp2"), const_cast<char*>("capturetarget"),
                     const_cast<char*>(target));
    }
    std::vector<std::future<std::string>> results;
    // Init-captures: clang 14 cannot capture the structured bindings themselves.
    for (auto& w : workers_)
      results.push_back(w->submit([wp = w.get(), key = key, value = value] {
        wp->putSetting(key, value);
        return wp->getSetting(key);
      }));
    for (std::size_t i = 0; i < workers_.size(); ++i) {
      SettingCheck c{info_[i].name, key, value, {}, {}};
      try {
        c.readBack = workers_[i]->await(results[i], options_.callTimeoutS, "set " + key);
        if (!settingsMatch(value, c.readBack) && options_.log)
          options_.log(concat("camera ", c.camera, ": ", key, " reads back '", c.readBack,
                              "', not '", value, "'"));
      } catch (const Error& e) {
        c.error = e.what();
      }
      out.push_back(c);
    }
  }
  return out;
}

std::string CameraRig::setting(int camera, const std::string& key) {
  Worker& w = *workers_.at(static_cast<std::size_t>(camera));
  auto f = w.submit([&w, key] { return w.getSetting(key); });
  return w.await(f, options_.callTimeoutS, "get " + key);
}

std::vector<std::string> CameraRig::settingNames(int camera) {
  Worker& w = *workers_.at(static_cast<std::size_t>(camera));
  auto f = w.submit([&w] { return w.listSettings(); });
  return w.await(f, options_.callTimeoutS, "config");
}

CaptureReport CameraRig::capture(const std::filesystem::path& dir, const CaptureOptions& options,
                                 const JobContext& ctx) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) fail(dir.string(), ": not a folder");
  CaptureReport report;
  report.trigger = options.fire ? "hardware" : "software";
  const std::size_t n = workers_.size();
  report.cameras.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    report.cameras[i].camera = info_[i].name;
    report.cameras[i].serial = info_[i].serial;
    workers_[i]->setCancel(false);
  }
  // Arm: drain stale events on every camera.
  std::vector<std::future<void>> armed;
  for (auto& w : workers_) armed.push_back(w->submit([wp = w.get()] { wp->drainEvents(); }));
  std::vector<bool> ready(n, true);
  for (std::size_t i = 0; i < n; ++i) {
    try {
      workers_[i]->await(armed[i], options_.callTimeoutS, "arming");
    } catch (const Error& e) {
      report.cameras[i].error = e.what();
      ready[i] = false;
    }
  }

  const auto t0 = Clock::now();
  const int count = options.filesPerCamera;
  const double timeout = options_.fileTimeoutS;
  std::vector<std::future<std::vector<CameraFilePath>>> shots(n);
  std::vector<std::shared_ptr<std::pair<double, double>>> triggerTimes(n);
  if (!options.fire) {
    // Software trigger: every camera's trigger at one instant, on its own thread.
    const auto go = Clock::now() + std::chrono::milliseconds(30);
    for (std::size_t i = 0; i < n; ++i) {
      if (!ready[i]) continue;
      // The timestamps go back through the future: a job may outlive this call (watchdog).
      auto stamps = std::make_shared<std::pair<double, double>>(0.0, 0.0);
      triggerTimes[i] = stamps;
      shots[i] = workers_[i]->submit([wp = workers_[i].get(), stamps, go, t0, count, timeout] {
        std::this_thread::sleep_until(go);
        stamps->first = secondsSince(t0);
        wp->trigger();
        stamps->second = secondsSince(t0);
        return wp->waitForFiles(count, timeout);
      });
    }
  } else {
    for (std::size_t i = 0; i < n; ++i)
      if (ready[i])
        shots[i] = workers_[i]->submit(
            [wp = workers_[i].get(), count, timeout] { return wp->waitForFiles(count, timeout); });
    std::vector<double> xsync;
    try {
      xsync = options.fire();
    } catch (const Error& e) {
      // Nothing fired: the waits are cancelled and every camera reports why.
      for (auto& w : workers_) w->setCancel(true);
      for (std::size_t i = 0; i < n; ++i) {
        if (!ready[i]) continue;
        shots[i].wait_for(std::chrono::duration<double>(options_.callTimeoutS));
        report.cameras[i].error = concat("hardware trigger: ", e.what());
        ready[i] = false;
      }
      for (auto& w : workers_) w->setCancel(false);
    }
    for (std::size_t i = 0; i < n && i < xsync.size(); ++i) report.cameras[i].shutterS = xsync[i];
  }

  // Download on each camera's worker as soon as its files are there.
  std::vector<std::future<std::pair<std::vector<DownloadedFile>, std::string>>> downloads(n);
  const double waitTimeout = options_.fileTimeoutS + options_.callTimeoutS;
  for (std::size_t i = 0; i < n; ++i) {
    if (!ready[i]) continue;
    try {
      std::vector<CameraFilePath> files = workers_[i]->await(shots[i], waitTimeout, "capture");
      if (triggerTimes[i]) {
        report.cameras[i].triggerStartS = triggerTimes[i]->first;
        report.cameras[i].triggerEndS = triggerTimes[i]->second;
      }
      const std::filesystem::path stem = dir / (options.prefix + info_[i].name + "-");
      const bool keep = options.keepOnCard;
      const int camera = static_cast<int>(i);
      downloads[i] = workers_[i]->submit([wp = workers_[i].get(), files, stem, keep, dir, camera,
                                          fileName = options.fileName, onFile = options.onFile] {
        // The files already on disk are reported even when a later one fails.
        std::pair<std::vector<DownloadedFile>, std::string> got;
        for (const auto& f : files) {
          try {
            const std::filesystem::path target =
                fileName ? dir / fileName(camera, f.name)
                         : std::filesystem::path(stem.string() + f.name);
            got.first.push_back(wp->download(f, target, keep, {}));
            if (onFile) onFile(camera, got.first.back());
          } catch (const LinkError&) {
            throw;
          } catch (const Error& e) {
            got.second = e.what();
            break;
          }
        }
        return got;
      });
    } catch (const Cancelled&) {
      for (auto& w : workers_) w->setCancel(true);
      throw;
    } catch (const Error& e) {
      report.cameras[i].error = e.what();
      ready[i] = false;
    }
    if (ctx.cancelled())
      for (auto& w : workers_) w->setCancel(true);
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!ready[i]) continue;
    try {
      // Downloads are long: the watchdog allows the chunk timeout per MiB-ish, generously.
      auto [files, error] =
          workers_[i]->await(downloads[i], 10 * options_.callTimeoutS, "download");
      report.cameras[i].files = std::move(files);
      report.cameras[i].error = error;
      if (error.empty()) workers_[i]->markOk();
      ctx.report(static_cast<double>(i + 1) / static_cast<double>(n));
    } catch (const Cancelled&) {
      report.cameras[i].error = "cancelled";
    } catch (const Error& e) {
      report.cameras[i].error = e.what();
    }
  }
  report.seconds = secondsSince(t0);
  double lo = 1e300, hi = -1e300;
  for (const auto& c : report.cameras) {
    const double t = report.trigger == "software" ? c.triggerEndS : c.shutterS;
    if (!c.error.empty() || (report.trigger == "hardware" && t < 0)) continue;
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  report.spreadS = hi >= lo ? hi - lo : 0;
  if (ctx.cancelled()) throw Cancelled();
  return report;
}

std::vector<std::filesystem::path> CameraRig::liveView(int camera, int frames, double maxFps,
                                                       const std::filesystem::path& dir,
                                                       const JobContext& ctx) {
  Worker& w = *workers_.at(static_cast<std::size_t>(camera));
  w.setCancel(false);
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) fail(dir.string(), ": not a folder");
  std::vector<std::filesystem::path> out;
  const auto period = std::chrono::duration<double>(maxFps > 0 ? 1.0 / maxFps : 0.0);
  auto next = Clock::now();
  for (int i = 0; i < frames; ++i) {
    if (ctx.cancelled()) throw Cancelled();
    std::this_thread::sleep_until(next);
    next += std::chrono::duration_cast<Clock::duration>(period);
    auto f = w.submit([&w] { return w.preview(); });
    const std::string jpeg = w.await(f, options_.callTimeoutS, "live view");
    char number[16];
    std::snprintf(number, sizeof number, "%04d", i + 1);
    const auto path =
        dir / concat(info_[static_cast<std::size_t>(camera)].name, "-live-", number, ".jpg");
    if (std::filesystem::exists(path, ec)) fail(path.string(), ": exists (never overwritten)");
    writeFileAtomic(path, jpeg);
    out.push_back(path);
    ctx.report(static_cast<double>(i + 1) / frames);
  }
  return out;
}

std::vector<std::string> CameraRig::previewAll(std::vector<std::string>* errors) {
  const std::size_t n = workers_.size();
  std::vector<std::future<std::string>> frames;
  for (auto& w : workers_) {
    w->setCancel(false);
    frames.push_back(w->submit([wp = w.get()] { return wp->preview(); }));
  }
  std::vector<std::string> out(n);
  if (errors) errors->assign(n, std::string());
  for (std::size_t i = 0; i < n; ++i) {
    try {
      out[i] = workers_[i]->await(frames[i], options_.callTimeoutS, "live view");
    } catch (const Error& e) {
      if (errors) (*errors)[i] = e.what();
    }
  }
  return out;
}

std::vector<CameraHealth> CameraRig::health() const {
  std::vector<CameraHealth> out;
  for (const auto& w : workers_) out.push_back(w->health());
  return out;
}

std::vector<std::string> CameraRig::advice() const {
  std::vector<std::string> out;
  // gvfs's gphoto2 monitor claims cameras ("Could not claim the USB device", §1.1).
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc", ec)) {
    std::ifstream comm(entry.path() / "comm");
    std::string name;
    if (comm && std::getline(comm, name) && name.rfind("gvfs-gphoto2", 0) == 0) {
      out.push_back(
          "gvfs-gphoto2-volume-monitor is running and may hold the cameras: stop it "
          "(systemctl --user stop gvfs-gphoto2-volume-monitor) or unmount with gio mount -s "
          "gphoto2");
      break;
    }
  }
  // USB 2.0 buses shared by many cameras slow the downloads (§1.7).
  std::map<std::string, int> perBus;
  for (const auto& c : info_)
    if (c.port.rfind("usb:", 0) == 0) ++perBus[c.port.substr(4, 3)];
  for (const auto& [bus, count] : perBus)
    if (count > 3)
      out.push_back(concat(count, " cameras share USB bus ", bus,
                           ": spread them over three or more root ports for faster downloads"));
  return out;
}

}  // namespace skin::camera
