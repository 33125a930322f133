#pragma once
// Capture sessions (docs/formats.md "Capture session"): the preset's protocol run on every camera
// of the rig into a session folder that loses nothing — session.json, an append-only journal
// synced line by line, and per-camera files named by camera, light and shot number, each with
// its SHA-256. Files are never overwritten; an interrupted session (crash, power loss, a camera
// that dropped) is found by its journal and can be resumed or closed; verification re-checks
// every file. Plain C++ over the camera rig and the LED controller; the CLI and the GUI share it.
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/jobs/job.h"
#include "core/rig/rig_profile.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/capture/capture_preset.h"
#include "hardware/capture/exposure.h"
#include "hardware/capture/sphere_lights.h"

namespace skin::capture {

struct SessionInfo {
  std::string subject;       // the subject's id (a file-name token is not required)
  std::string operatorName;  // default: the login name
  std::string rigSource;     // where the rig profile came from ("built-in default" or a path)
  nlohmann::json fitHint;    // how the shots decode for a fit (RigConnection::fitHint), or null
  // Throws skin::Error naming the field and the value: a fit hint is null or an object with
  // input_encoding (linear | srgb | camera) and a positive white_level.
  void check() const;
};

struct StepResult {
  int step = -1;
  std::string light;
  int shot = 0;
  bool complete = false;
  std::vector<std::string> failures;  // "camera: why"
  std::vector<ExposureCheck> exposure;
  double spreadS = 0, seconds = 0;
  nlohmann::json toJson() const;
};

struct SessionResult {
  std::filesystem::path dir;
  std::string state;                                    // complete | interrupted | closed
  std::vector<StepResult> steps;                        // what this call captured
  std::vector<std::string> recovered, removedPartials;  // resume/close: files found after a crash
  std::string interruption;                             // why the session stopped before its end
  nlohmann::json toJson() const;
};

struct Problem {
  std::string severity;  // error | warning
  std::string kind;      // missing | checksum | size | unjournaled | partial | journal | step |
                         // exposure | state
  std::string path;      // relative to the session folder, when about a file
  std::string message;
};

struct VerifyReport {
  std::filesystem::path dir;
  std::string state;  // complete | interrupted | closed | in-use
  int files = 0;      // journaled files checked
  std::vector<Problem> problems;
  bool ok() const;  // no errors (warnings allowed)
  nlohmann::json toJson() const;
};

// A session's files of one camera, for fitting: the broadband and blue-mix shots of the latest
// complete shot of each role.
struct ViewPair {
  std::string camera, serial;
  std::filesystem::path broadband, blueMix;
};

// The session workflow, one function per use. The CLI's `capture` commands and the Capture
// workspace gather options, call these and present the result.
namespace session {

using Log = std::function<void(const std::string&)>;

// Creates `dir` (it must not exist) and runs the whole preset. A step that not every camera
// completed stops the session there, lights off, state "interrupted" (resume redoes it).
// Cancel and errors leave the rig dark and the journal consistent, then rethrow.
SessionResult run(const std::filesystem::path& dir, const CapturePreset& preset,
                  const SessionInfo& info, const RigProfile& rig, camera::CameraRig& cameras,
                  SphereLights& lights, const JobContext& ctx = {}, const Log& log = {});
// Finishes an interrupted session: completes the journal (a torn last line, files renamed but
// not journaled, partial downloads removed), then captures again from the first step not every
// camera completed. The rig must have the session's cameras (by serial number).
SessionResult resume(const std::filesystem::path& dir, camera::CameraRig& cameras,
                     SphereLights& lights, const JobContext& ctx = {}, const Log& log = {});
// Closes an interrupted session without capturing (its journal completed as in resume).
SessionResult close(const std::filesystem::path& dir, const Log& log = {});
VerifyReport verify(const std::filesystem::path& dir, const JobContext& ctx = {});
// The sessions directly in `parent` that are interrupted (no close record, nobody writing).
std::vector<std::filesystem::path> interrupted(const std::filesystem::path& parent);
nlohmann::json readInfo(const std::filesystem::path& dir);  // session.json
// The rig profile recorded in session.json (what resume lights the sphere with).
RigProfile rigProfileOf(const std::filesystem::path& dir);
// The state by the journal (session.json's may be stale after a crash): complete | closed |
// in-use (another process writes it) | interrupted.
std::string stateOf(const std::filesystem::path& dir);
std::vector<ViewPair> viewPairs(const std::filesystem::path& dir);
// The room a session needs on the disk of `dir`, and the check made before capturing.
std::uintmax_t bytesNeeded(const CapturePreset& preset, int cameras, int steps);
void checkDiskSpace(const std::filesystem::path& dir, std::uintmax_t needed);

}  // namespace session

}  // namespace skin::capture
