#include "hardware/camera/camera_worker.h"

namespace skin::camera {

using namespace gphoto;

CameraRig::Worker::Worker(CameraInfo info, const RigOptions& options, PortRegistry& ports)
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

void CameraRig::Worker::beginShutdown() {
  cancel_ = true;
  {
    std::lock_guard lock(mutex_);
    jobs_.clear();
    jobs_.push_back([this] { closeCamera(); });
    stopping_ = true;
  }
  wake_.notify_all();
}

CameraRig::Worker::~Worker() {
  beginShutdown();
  thread_.join();
  gp_context_unref(context_);
}

CameraHealth CameraRig::Worker::health() const {
  std::lock_guard lock(mutex_);
  return {info_.name, info_.serial, info_.port, state_, reconnects_, lastError_};
}

void CameraRig::Worker::openCamera() {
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

void CameraRig::Worker::closeCamera() {
  if (!camera_) return;
  std::lock_guard global(gphotoLock());
  gp_camera_exit(camera_, context_);
  gp_camera_unref(camera_);
  restoreStandardInput();
  camera_ = nullptr;
}

bool CameraRig::Worker::refindUsb() {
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

void CameraRig::Worker::setPort(const std::string& port) {
  std::lock_guard lock(mutex_);
  info_.port = port;
}

void CameraRig::Worker::reconnect() {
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

std::string CameraRig::Worker::readProduct() {
  CameraWidget* w = nullptr;
  if (gp_camera_get_single_config(camera_, "cameramodel", &w, context_) < GP_OK) return {};
  std::string v = widgetText(w);
  gp_widget_free(w);
  return v;
}

std::string CameraRig::Worker::readSerial() {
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

void CameraRig::Worker::markOk() {
  std::lock_guard lock(mutex_);
  if (state_ != "hung") state_ = "ok";
}

std::string CameraRig::Worker::label(const std::string& what) const {
  return concat("camera ", info_.name.empty() ? info_.port : info_.name, ": ", what);
}

void CameraRig::Worker::requireOpen() {
  if (camera_) return;
  reconnect();
  if (!camera_) throw LinkError(label(concat("not connected (", health().lastError, ")")));
}

void CameraRig::Worker::note(const std::string& s) const {
  if (options_.log) options_.log(s);
}

void CameraRig::Worker::markFailed(const std::string& message, const char* state) {
  {
    std::lock_guard lock(mutex_);
    state_ = state;
    lastError_ = message;
  }
  note(message);
}

void CameraRig::Worker::loop() {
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

}  // namespace skin::camera
