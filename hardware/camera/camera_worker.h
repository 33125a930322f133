#pragma once
// One camera's worker (internal to hardware/camera): a thread and a GPContext of its own, a
// queue of calls, the watchdog that marks a camera hung and reconnects it. libgphoto2's
// contexts are per thread of use (docs/hardware.md §1.2); everything it does for the camera runs
// here. camera_worker.cpp: the connection; camera_io.cpp: settings, events, downloads.
#include <atomic>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "hardware/camera/camera_rig.h"
#include "hardware/camera/gphoto.h"

namespace skin::camera {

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

class CameraRig::Worker {
 public:
  Worker(CameraInfo info, const RigOptions& options, PortRegistry& ports);
  // Drops queued work (reconnects included) and queues the camera's exit; the destructor then
  // waits for it. A hung call is waited for: libgphoto2's own I/O timeouts end it.
  void beginShutdown();
  ~Worker();

  CameraInfo& info() { return info_; }
  CameraHealth health() const;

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
    } catch (const gphoto::LinkError& e) {
      markFailed(e.what(), "failed");
      submit([this] { reconnect(); });
      throw;
    }
  }

  // Calls on the worker thread.
  void openCamera();
  void closeCamera();
  // A USB camera comes back at a new bus address after a replug: found again by its serial.
  bool refindUsb();
  void setPort(const std::string& port);

  void reconnect();
  std::string readProduct();
  std::string readSerial();

  std::string getSetting(const std::string& key);
  void putSetting(const std::string& key, const std::string& value);
  std::vector<std::string> listSettings();

  // Drains pending events so that a shot's FILE_ADDED is its own.
  void drainEvents();
  void trigger();
  // The files a shot adds, waited for by events.
  std::vector<CameraFilePath> waitForFiles(int count, double timeoutS);
  DownloadedFile download(const CameraFilePath& file, const std::filesystem::path& target,
                          bool keep, const std::function<void(std::size_t)>& progress);
  std::string preview();

  void setCancel(bool on) { cancel_ = on; }
  void markOk();

 private:
  std::string label(const std::string& what) const;
  // A camera lost earlier (unplugged, hung) is reconnected on its next use.
  void requireOpen();
  void note(const std::string& s) const;
  void markFailed(const std::string& message, const char* state);
  void loop();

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

}  // namespace skin::camera
