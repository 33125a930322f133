#pragma once
// The camera rig through libgphoto2 (docs/hardware.md): detection, identity
// by serial number, one worker thread and GPContext per camera, one process-wide lock around
// module loading, init/exit and the process-global capture target (Debian's 2.5.30 lacks the
// upstream locking fix), configuration with read-back, software or hardware triggering with
// per-camera timestamps, event-driven file waits, chunked downloads with SHA-256 and cancel,
// live view at a bounded rate, and a watchdog per camera. Plain C++ (no Qt), so the CLI, the
// GUI and the tests share it.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/jobs/job.h"

namespace skin::camera {

struct CameraInfo {
  std::string model;    // "Canon EOS 800D", "PTP/IP Camera"
  std::string port;     // "usb:001,005", "ptpip:127.0.0.1:15741:15741"
  std::string serial;   // DeviceInfo's serial number (known once the camera is open)
  std::string product;  // DeviceInfo's model ("Canon EOS 800D"), once open
  std::string name;     // the operator's name for it (by serial), else the serial
  nlohmann::json toJson() const;
};

// The cameras on USB (gp_camera_autodetect) followed by one "PTP/IP Camera" per given port
// (PTP/IP is never auto-detected). Serial numbers are filled in by CameraRig::open.
std::vector<CameraInfo> detectCameras(const std::vector<std::string>& ptpipPorts);

// Operator-given camera names by serial number, kept in a JSON file (default
// $XDG_CONFIG_HOME/skinstudio/cameras.json, else ~/.config/skinstudio/cameras.json).
class CameraNames {
 public:
  static std::filesystem::path defaultPath();
  // A missing file is an empty list; a malformed one throws naming the file.
  static CameraNames load(const std::filesystem::path& path = defaultPath());
  std::string nameOf(const std::string& serial) const;  // the serial itself when unnamed
  // Throws for an empty name, one with a path separator, or one another serial already has.
  void set(const std::string& serial, const std::string& name);
  void save() const;  // atomically
  const std::map<std::string, std::string>& all() const { return names_; }

 private:
  std::filesystem::path path_;
  std::map<std::string, std::string> names_;
};

struct RigOptions {
  std::string captureTarget = "card";  // card | sdram; process-global in libgphoto2 (§1.4)
  double callTimeoutS = 20;            // watchdog: a camera call that takes longer is hung
  double fileTimeoutS = 20;            // how long a shot's files may take to appear
  std::size_t chunkBytes = 1u << 20;   // download chunk (progress and cancel act between chunks)
  std::function<void(const std::string&)> log;  // warnings for the operator (any thread)
  // Throws skin::Error naming the field and the value.
  void check() const;
};

// A read-back value equals the wanted one, also when written differently ("1/125", "0.0080s").
bool settingsMatch(const std::string& wanted, const std::string& readBack);

struct SettingCheck {
  std::string camera, key, wanted, readBack, error;
  bool ok() const { return error.empty() && settingsMatch(wanted, readBack); }
};

struct DownloadedFile {
  std::string cameraPath;  // folder/name on the camera
  std::filesystem::path path;
  std::uint64_t bytes = 0;
  std::string sha256;
  double seconds = 0;
};

struct CameraCapture {
  std::string camera, serial;
  double triggerStartS = 0, triggerEndS = 0;  // since the capture began (software trigger)
  double shutterS = -1;                       // X-sync time (hardware trigger), when reported
  std::vector<DownloadedFile> files;
  std::string error;  // empty: every expected file arrived and was verified
};

// How the shutters open: each camera's remote release (software), or the LED controller's
// camera outputs (hardware). The files and JSON spell it "software" | "hardware".
enum class Trigger { Software, Hardware };
const char* triggerName(Trigger trigger);
std::optional<Trigger> parseTrigger(std::string_view name);  // nullopt: neither spelling

struct CaptureReport {
  Trigger trigger = Trigger::Software;
  std::vector<CameraCapture> cameras;
  double spreadS = 0;  // max − min of the trigger returns (software) or X-syncs (hardware)
  double seconds = 0;  // trigger to the last file on disk
  bool complete() const;
  nlohmann::json toJson() const;
};

struct CaptureOptions {
  int filesPerCamera = 1;  // 2 for RAW+JPEG
  bool keepOnCard = false;
  std::string prefix;  // file names: <prefix><camera>-<camera's file name>
  // Overrides the names: a camera's file relative to the capture folder (its sub-folders must
  // exist), from the camera's index and the file's name on the camera.
  std::function<std::string(int camera, const std::string& cameraFileName)> fileName;
  // Called on the camera's worker as each file is safe on disk (synced and renamed); a crash
  // after it loses nothing the callback recorded.
  std::function<void(int camera, const DownloadedFile&)> onFile;
  // Hardware triggering: called once every camera is armed; fires them (the LED controller's
  // sequence) and returns each camera's X-sync time in seconds (negative: not reported), in the
  // rig's camera order. Empty: software triggering (Canon remote release or InitiateCapture).
  std::function<std::vector<double>()> fire;
  // Throws skin::Error naming the field and the value.
  void check() const;
};

struct CameraHealth {
  std::string camera, serial, port, state;  // state: ok | hung | reconnected | failed
  int reconnects = 0;
  std::string lastError;
};

class CameraRig {
 public:
  explicit CameraRig(RigOptions options = {});
  ~CameraRig();
  CameraRig(const CameraRig&) = delete;
  CameraRig& operator=(const CameraRig&) = delete;

  // Opens every camera on its own worker (init serialised by the global lock), reads its serial
  // number and names it. Throws naming the camera (model and port) that could not be opened.
  void open(std::vector<CameraInfo> cameras, const CameraNames& names = {});
  const std::vector<CameraInfo>& cameras() const { return info_; }
  int indexOf(const std::string& nameOrSerial) const;  // throws naming the value and the list

  // Sets each KEY=VALUE on every camera, reads it back and reports per camera; capturetarget
  // is written once, process-wide. A key a camera lacks is reported, not thrown.
  std::vector<SettingCheck> configure(const std::vector<std::pair<std::string, std::string>>& s);
  std::string setting(int camera, const std::string& key);  // the current value, as text
  std::vector<std::string> settingNames(int camera);        // every widget path of its config

  // One shot on every camera into the existing folder `dir`: arm, trigger, wait for the files,
  // download them (chunked, SHA-256, atomically renamed; an existing file is never replaced).
  // A camera that fails is reported in its entry; the others finish and keep their files.
  CaptureReport capture(const std::filesystem::path& dir, const CaptureOptions& options,
                        const JobContext& ctx = {});

  // `frames` live-view frames of one camera into `dir`, at most `maxFps` per second.
  std::vector<std::filesystem::path> liveView(int camera, int frames, double maxFps,
                                              const std::filesystem::path& dir,
                                              const JobContext& ctx = {});

  // One live-view frame (JPEG bytes) from every camera at once; a camera that fails gives an
  // empty frame and its message in `errors` (same order as cameras()).
  std::vector<std::string> previewAll(std::vector<std::string>* errors = nullptr);

  std::vector<CameraHealth> health() const;
  // Advice for the operator: gvfs holding cameras, USB buses shared by many cameras.
  std::vector<std::string> advice() const;

  class Worker;

 private:
  std::unique_ptr<struct PortRegistry> ports_;  // declared before the workers, which use it
  RigOptions options_;
  std::vector<CameraInfo> info_;
  std::vector<std::unique_ptr<Worker>> workers_;
};

}  // namespace skin::camera
