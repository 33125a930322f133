#include "hardware/camera/camera_rig.h"

#include <algorithm>
#include <csignal>
#include <fstream>
#include <map>
#include <set>
#include <thread>
#include <tuple>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "hardware/camera/camera_worker.h"

namespace skin::camera {

using namespace gphoto;

const char* triggerName(Trigger trigger) {
  return trigger == Trigger::Hardware ? "hardware" : "software";
}

std::optional<Trigger> parseTrigger(std::string_view name) {
  if (name == "software") return Trigger::Software;
  if (name == "hardware") return Trigger::Hardware;
  return std::nullopt;
}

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
    if (trigger == Trigger::Software) {
      e["trigger_start_s"] = c.triggerStartS;
      e["trigger_end_s"] = c.triggerEndS;
    } else if (c.shutterS >= 0) {
      e["xsync_s"] = c.shutterS;
    }
    if (!c.error.empty()) e["error"] = c.error;
    cams.push_back(e);
  }
  return {{"trigger", triggerName(trigger)},
          {"cameras", cams},
          {"spread_s", spreadS},
          {"seconds", seconds},
          {"complete", complete()}};
}

void RigOptions::check() const {
  if (captureTarget != "card" && captureTarget != "sdram")
    fail("capture target '", captureTarget, "': expected card or sdram");
  if (!(callTimeoutS > 0 && callTimeoutS <= 3600))
    fail("rig options: callTimeoutS = ", callTimeoutS, " is not in (0, 3600] s");
  if (!(fileTimeoutS > 0 && fileTimeoutS <= 3600))
    fail("rig options: fileTimeoutS = ", fileTimeoutS, " is not in (0, 3600] s");
  if (chunkBytes < 1024 || chunkBytes > (std::size_t{1} << 30))
    fail("rig options: chunkBytes = ", chunkBytes, " is not in 1 KiB..1 GiB");
}

void CaptureOptions::check() const {
  if (filesPerCamera < 1 || filesPerCamera > 16)
    fail("capture options: filesPerCamera = ", filesPerCamera, " is not in 1..16");
  if (prefix.find('/') != std::string::npos)
    fail("capture options: prefix '", prefix, "' names a folder (a file-name prefix has no '/')");
}

CameraRig::CameraRig(RigOptions options) : options_(std::move(options)) {
  options_.check();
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

namespace {

using Workers = std::vector<std::unique_ptr<CameraRig::Worker>>;
using Shot = std::future<std::vector<CameraFilePath>>;
using Downloads = std::future<std::pair<std::vector<DownloadedFile>, std::string>>;

// Arms every camera (drains stale events); a camera that fails is not ready.
std::vector<bool> armAll(Workers& workers, CaptureReport& report, double timeoutS) {
  std::vector<std::future<void>> armed;
  for (auto& w : workers) armed.push_back(w->submit([wp = w.get()] { wp->drainEvents(); }));
  std::vector<bool> ready(workers.size(), true);
  for (std::size_t i = 0; i < workers.size(); ++i) {
    try {
      workers[i]->await(armed[i], timeoutS, "arming");
    } catch (const Error& e) {
      report.cameras[i].error = e.what();
      ready[i] = false;
    }
  }
  return ready;
}

// Software trigger: every camera's trigger at one instant, on its own thread. The timestamps go
// back through shared pairs: a job may outlive the capture (watchdog).
std::vector<Shot> triggerSoftware(Workers& workers, const std::vector<bool>& ready,
                                  Clock::time_point t0, int count, double timeoutS,
                                  std::vector<std::shared_ptr<std::pair<double, double>>>& times) {
  std::vector<Shot> shots(workers.size());
  const auto go = Clock::now() + std::chrono::milliseconds(30);
  for (std::size_t i = 0; i < workers.size(); ++i) {
    if (!ready[i]) continue;
    auto stamps = std::make_shared<std::pair<double, double>>(0.0, 0.0);
    times[i] = stamps;
    shots[i] = workers[i]->submit([wp = workers[i].get(), stamps, go, t0, count, timeoutS] {
      std::this_thread::sleep_until(go);
      stamps->first = secondsSince(t0);
      wp->trigger();
      stamps->second = secondsSince(t0);
      return wp->waitForFiles(count, timeoutS);
    });
  }
  return shots;
}

// Hardware trigger: every ready camera waits for its files, then `fire` opens the shutters.
std::vector<Shot> triggerHardware(Workers& workers, std::vector<bool>& ready,
                                  const CaptureOptions& options, int count, double timeoutS,
                                  double callTimeoutS, CaptureReport& report) {
  const std::size_t n = workers.size();
  std::vector<Shot> shots(n);
  for (std::size_t i = 0; i < n; ++i)
    if (ready[i])
      shots[i] = workers[i]->submit(
          [wp = workers[i].get(), count, timeoutS] { return wp->waitForFiles(count, timeoutS); });
  std::vector<double> xsync;
  try {
    xsync = options.fire();
  } catch (const Error& e) {
    // Nothing fired: the waits are cancelled and every camera reports why.
    for (auto& w : workers) w->setCancel(true);
    for (std::size_t i = 0; i < n; ++i) {
      if (!ready[i]) continue;
      shots[i].wait_for(std::chrono::duration<double>(callTimeoutS));
      report.cameras[i].error = concat("hardware trigger: ", e.what());
      ready[i] = false;
    }
    for (auto& w : workers) w->setCancel(false);
  }
  for (std::size_t i = 0; i < n && i < xsync.size(); ++i) report.cameras[i].shutterS = xsync[i];
  return shots;
}

// Queues one camera's downloads on its worker; the files already on disk are reported even when
// a later one fails.
Downloads startDownload(CameraRig::Worker& w, int camera, std::vector<CameraFilePath> files,
                        const std::filesystem::path& dir, const std::filesystem::path& stem,
                        const CaptureOptions& options) {
  return w.submit([wp = &w, files = std::move(files), stem, keep = options.keepOnCard, dir, camera,
                   fileName = options.fileName, onFile = options.onFile] {
    std::pair<std::vector<DownloadedFile>, std::string> got;
    for (const auto& f : files) {
      try {
        const std::filesystem::path target = fileName
                                                 ? dir / fileName(camera, f.name)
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
}

// The spread of the trigger returns (software) or X-syncs (hardware) of the cameras that worked.
double spreadOf(const CaptureReport& report) {
  double lo = 1e300, hi = -1e300;
  for (const auto& c : report.cameras) {
    const double t = report.trigger == Trigger::Software ? c.triggerEndS : c.shutterS;
    if (!c.error.empty() || (report.trigger == Trigger::Hardware && t < 0)) continue;
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  return hi >= lo ? hi - lo : 0;
}

}  // namespace

CaptureReport CameraRig::capture(const std::filesystem::path& dir, const CaptureOptions& options,
                                 const JobContext& ctx) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) fail(dir.string(), ": not a folder");
  options.check();
  CaptureReport report;
  report.trigger = options.fire ? Trigger::Hardware : Trigger::Software;
  const std::size_t n = workers_.size();
  report.cameras.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    report.cameras[i].camera = info_[i].name;
    report.cameras[i].serial = info_[i].serial;
    workers_[i]->setCancel(false);
  }
  std::vector<bool> ready = armAll(workers_, report, options_.callTimeoutS);

  const auto t0 = Clock::now();
  std::vector<std::shared_ptr<std::pair<double, double>>> triggerTimes(n);
  std::vector<Shot> shots =
      options.fire ? triggerHardware(workers_, ready, options, options.filesPerCamera,
                                     options_.fileTimeoutS, options_.callTimeoutS, report)
                   : triggerSoftware(workers_, ready, t0, options.filesPerCamera,
                                     options_.fileTimeoutS, triggerTimes);

  // Download on each camera's worker as soon as its files are there.
  std::vector<Downloads> downloads(n);
  const double waitTimeout = options_.fileTimeoutS + options_.callTimeoutS;
  for (std::size_t i = 0; i < n; ++i) {
    if (!ready[i]) continue;
    try {
      std::vector<CameraFilePath> files = workers_[i]->await(shots[i], waitTimeout, "capture");
      if (triggerTimes[i]) {
        report.cameras[i].triggerStartS = triggerTimes[i]->first;
        report.cameras[i].triggerEndS = triggerTimes[i]->second;
      }
      downloads[i] = startDownload(*workers_[i], static_cast<int>(i), std::move(files), dir,
                                   dir / (options.prefix + info_[i].name + "-"), options);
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
  report.spreadS = spreadOf(report);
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
