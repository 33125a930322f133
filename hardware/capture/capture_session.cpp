#include "hardware/capture/capture_session.h"

#include <pwd.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <thread>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "hardware/capture/session_state.h"

namespace skin::capture {

namespace fs = std::filesystem;
using namespace detail;

namespace {

std::string loginName() {
  if (const char* user = std::getenv("USER"); user && *user) return user;
  if (const passwd* pw = ::getpwuid(::getuid())) return pw->pw_name;
  return "unknown";
}

// Test hook (docs/hardware.md "Fault injection"): the process kills itself after this many files
// are on disk and before the last one is journaled — the worst moment for a crash.
int killAfterFiles() {
  const char* v = std::getenv("SKINSTUDIO_FAULT_KILL_AFTER_FILES");
  return v && *v ? std::atoi(v) : 0;
}

// What the download callbacks share with the step: a camera's download can outlive the step that
// started it (the watchdog gives up on a hung call), and a late file must not be journaled after
// the step is over — it stays on disk unjournaled, which verify reports and resume recovers.
struct FileSink {
  std::mutex mutex;
  JournalWriter* journal = nullptr;    // null once the step is over
  std::vector<SessionCamera> cameras;  // the session's cameras by rig index
  fs::path dir;
  int killAfter = 0, filesSeen = 0;
};

// The session's cameras by rig index (the file-name token), matched by serial: every camera of
// the rig must be in the session and every camera of the session connected.
std::vector<SessionCamera> sessionCamerasOf(const fs::path& dir, const JournalState& s,
                                            const camera::CameraRig& cameras) {
  std::vector<SessionCamera> byRigIndex;
  for (const auto& c : cameras.cameras()) {
    const int k = s.cameraIndexBySerial(c.serial);
    if (k < 0)
      fail(dir.string(), ": camera ", c.name, " (serial ", c.serial, ") is not in this session");
    byRigIndex.push_back(s.cameras[static_cast<std::size_t>(k)]);
  }
  if (byRigIndex.size() != s.cameras.size()) {
    for (const auto& c : s.cameras) {
      bool found = false;
      for (const auto& rc : cameras.cameras()) found = found || rc.serial == c.serial;
      if (!found)
        fail(dir.string(), ": the session's camera ", c.name, " (serial ", c.serial,
             ") is not connected");
    }
  }
  return byRigIndex;
}

// Everything one step's capture needs besides the rig.
struct StepRun {
  const fs::path& dir;
  JournalState& s;
  JournalWriter& journal;
  SphereLights& lights;
  const session::Log& log;
  std::shared_ptr<FileSink> sink;
};

camera::CaptureOptions stepCaptureOptions(StepRun& run, int k, int shot) {
  const CaptureStep& step = run.s.preset.steps[static_cast<std::size_t>(k)];
  camera::CaptureOptions o;
  o.filesPerCamera = run.s.preset.filesPerCamera;
  o.fileName = [sink = run.sink, light = step.light, shot](int camera, const std::string& onCard) {
    return shotFileName(sink->cameras[static_cast<std::size_t>(camera)].name, light, shot,
                        lowerExtension(onCard));
  };
  o.onFile = [sink = run.sink, k, shot, light = step.light](int camera,
                                                            const camera::DownloadedFile& f) {
    std::lock_guard lock(sink->mutex);
    if (!sink->journal) return;  // the step is over: left for resume to recover
    if (sink->killAfter > 0 && ++sink->filesSeen == sink->killAfter) ::raise(SIGKILL);
    const auto& c = sink->cameras[static_cast<std::size_t>(camera)];
    sink->journal->append({{"event", "file"},
                           {"step", k},
                           {"light", light},
                           {"shot", shot},
                           {"camera", c.name},
                           {"serial", c.serial},
                           {"path", fs::relative(f.path, sink->dir).string()},
                           {"camera_path", f.cameraPath},
                           {"bytes", f.bytes},
                           {"sha256", f.sha256}});
  };
  return o;
}

// One step: its light, the shutters of every camera, the files journaled as they arrive.
// `ctx` is the step's share of the progress bar.
StepResult captureStep(StepRun& run, int k, camera::CameraRig& cameras, const JobContext& ctx) {
  JournalState& s = run.s;
  const CaptureStep& step = s.preset.steps[static_cast<std::size_t>(k)];
  const int shot = ++s.lastShot;
  s.latestShot[k] = shot;
  run.journal.append({{"event", "step-begin"}, {"step", k}, {"light", step.light}, {"shot", shot}});
  if (!step.prompt.empty()) {
    if (run.log) run.log(concat(step.light, ": ", step.prompt));
    run.journal.append({{"event", "prompt"}, {"step", k}, {"text", step.prompt}});
  }
  camera::CaptureOptions o = stepCaptureOptions(run, k, shot);
  {
    std::lock_guard lock(run.sink->mutex);
    run.sink->journal = &run.journal;
  }
  const int n = static_cast<int>(run.sink->cameras.size());
  if (s.preset.trigger == camera::Trigger::Hardware) {
    o.fire = [&lights = run.lights, setting = step.setting, n, settle = s.preset.settleMs] {
      return lights.fire(setting, n, settle);
    };
  } else {
    run.lights.show(step.setting);
    run.journal.append({{"event", "lights"}, {"step", k}, {"light", step.setting.describe()}});
    std::this_thread::sleep_for(std::chrono::milliseconds(s.preset.settleMs));
  }
  if (ctx.cancelled()) throw Cancelled();  // before the shutters: nothing half-fired
  const camera::CaptureReport report = [&] {
    struct EndOfStep {  // also when capture throws
      FileSink& sink;
      ~EndOfStep() {
        std::lock_guard lock(sink.mutex);
        sink.journal = nullptr;
      }
    } end{*run.sink};
    return cameras.capture(run.dir, o, ctx.sub(0, 0.9, concat("capturing ", step.light)));
  }();
  StepResult sr;
  sr.step = k;
  sr.light = step.light;
  sr.shot = shot;
  sr.spreadS = report.spreadS;
  sr.seconds = report.seconds;
  for (std::size_t i = 0; i < report.cameras.size(); ++i) {
    const auto& c = report.cameras[i];
    if (!c.error.empty() || static_cast<int>(c.files.size()) < s.preset.filesPerCamera) {
      const auto& sc = run.sink->cameras[i];
      const std::string why = c.error.empty() ? std::string("files missing") : c.error;
      sr.failures.push_back(sc.name + ": " + why);
      run.journal.append({{"event", "camera-failed"},
                          {"step", k},
                          {"shot", shot},
                          {"camera", sc.name},
                          {"serial", sc.serial},
                          {"error", why}});
    }
  }
  for (const auto& c : report.cameras)
    for (const auto& f : c.files) {
      ExposureCheck unchecked;  // checked after the last light (checkExposures)
      unchecked.path = f.path.string();
      sr.exposure.push_back(unchecked);
    }
  sr.complete = sr.failures.empty();
  run.journal.append({{"event", "step-end"},
                      {"step", k},
                      {"light", step.light},
                      {"shot", shot},
                      {"complete", sr.complete},
                      {"spread_s", sr.spreadS},
                      {"seconds", sr.seconds}});
  return sr;
}

// Exposure sanity per camera and light, on all cores — after the last light, so that the two
// shots of the protocol follow each other as closely as the cameras allow. Each step's
// `exposure` holds its files' paths on entry.
void checkExposures(StepRun& run, std::vector<StepResult>& steps, int threads) {
  for (StepResult& sr : steps) {
    JobContext checks;
    checks.threads = threads;
    parallelFor(
        sr.exposure.size(),
        [&](std::size_t b, std::size_t e) {
          for (std::size_t i = b; i < e; ++i) {
            const fs::path file = sr.exposure[i].path;
            sr.exposure[i] = checkExposure(file, run.s.preset.exposure);
            sr.exposure[i].path = fs::relative(file, run.dir).string();
          }
        },
        checks, 1);
    for (const auto& x : sr.exposure) {
      nlohmann::json e = x.toJson();
      e["event"] = "exposure";
      run.journal.append(e);
      if (!x.problem.empty() && run.log) run.log(x.path + ": " + x.problem);
    }
  }
}

// Runs steps [from, end) of the preset; the journal is open and locked.
SessionResult runSteps(const fs::path& dir, JournalState& s, JournalWriter& journal, int from,
                       camera::CameraRig& cameras, SphereLights& lights, const JobContext& ctx,
                       const session::Log& log, SessionResult r) {
  r.dir = dir;
  StepRun run{dir, s, journal, lights, log, std::make_shared<FileSink>()};
  run.sink->cameras = sessionCamerasOf(dir, s, cameras);
  run.sink->dir = dir;
  run.sink->killAfter = killAfterFiles();
  const int steps = static_cast<int>(s.preset.steps.size());
  try {
    for (int k = from; k < steps; ++k) {
      if (ctx.cancelled()) throw Cancelled();
      const double lo = static_cast<double>(k - from) / (steps - from);
      const double hi = static_cast<double>(k - from + 1) / (steps - from);
      r.steps.push_back(captureStep(run, k, cameras, ctx.sub(lo, hi)));
      ctx.report(hi);
      const StepResult& sr = r.steps.back();
      if (!sr.complete) {
        std::string why;
        for (const auto& f : sr.failures) why += (why.empty() ? "" : "; ") + f;
        r.interruption = concat("step ", sr.light, " (shot ", sr.shot, "): ", why);
        break;
      }
    }
    lights.off();
    journal.append({{"event", "lights-off"}});
    checkExposures(run, r.steps, ctx.threads);
  } catch (const std::exception& e) {
    // The rig goes dark and the journal says why, whatever happened.
    try {
      lights.off();
      journal.append({{"event", "lights-off"}});
    } catch (const std::exception&) {
    }
    try {
      journal.append({{"event", "session-interrupted"}, {"reason", e.what()}});
      writeInfo(dir, s.info, "interrupted");
    } catch (const std::exception&) {
    }
    throw;
  }
  if (!r.interruption.empty()) {
    journal.append({{"event", "session-interrupted"}, {"reason", r.interruption}});
    writeInfo(dir, s.info, "interrupted");
    r.state = "interrupted";
    if (log) log(concat(dir.string(), ": interrupted at ", r.interruption));
  } else {
    journal.append({{"event", "session-close"}, {"state", "complete"}});
    writeInfo(dir, s.info, "complete");
    r.state = "complete";
  }
  return r;
}

}  // namespace

void SessionInfo::check() const {
  if (fitHint.is_null()) return;
  if (!fitHint.is_object()) fail("session info: fitHint ", fitHint.dump(), " is not an object");
  const auto encoding = fitHint.find("input_encoding");
  if (encoding == fitHint.end() || !encoding->is_string() ||
      (*encoding != "linear" && *encoding != "srgb" && *encoding != "camera"))
    fail("session info: fitHint.input_encoding ",
         encoding == fitHint.end() ? std::string("(missing)") : encoding->dump(),
         " is not linear, srgb or camera");
  const auto white = fitHint.find("white_level");
  if (white == fitHint.end() || !white->is_number() || !(white->get<double>() > 0))
    fail("session info: fitHint.white_level ",
         white == fitHint.end() ? std::string("(missing)") : white->dump(), " is not positive");
}

nlohmann::json StepResult::toJson() const {
  nlohmann::json ex = nlohmann::json::array();
  for (const auto& e : exposure) ex.push_back(e.toJson());
  return {{"step", step},         {"light", light}, {"shot", shot},        {"complete", complete},
          {"failures", failures}, {"exposure", ex}, {"spread_s", spreadS}, {"seconds", seconds}};
}

nlohmann::json SessionResult::toJson() const {
  nlohmann::json s = nlohmann::json::array();
  for (const auto& step : steps) s.push_back(step.toJson());
  nlohmann::json j = {{"session", dir.string()},
                      {"state", state},
                      {"steps", s},
                      {"recovered", recovered},
                      {"removed_partials", removedPartials}};
  if (!interruption.empty()) j["interruption"] = interruption;
  return j;
}

bool VerifyReport::ok() const {
  for (const auto& p : problems)
    if (p.severity == "error") return false;
  return true;
}

nlohmann::json VerifyReport::toJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : problems) {
    nlohmann::json j = {{"severity", p.severity}, {"kind", p.kind}, {"message", p.message}};
    if (!p.path.empty()) j["path"] = p.path;
    list.push_back(j);
  }
  return {{"session", dir.string()},
          {"state", state},
          {"files", files},
          {"ok", ok()},
          {"problems", list}};
}

namespace session {

std::uintmax_t bytesNeeded(const CapturePreset& preset, int cameras, int steps) {
  const double bytes = preset.expectedFileMiB * 1048576.0 * preset.filesPerCamera * cameras * steps;
  return static_cast<std::uintmax_t>(bytes * 1.1) + (1u << 20);  // headroom for the journal
}

void checkDiskSpace(const fs::path& dir, std::uintmax_t needed) {
  fs::path probe = dir;
  std::error_code ec;
  while (!probe.empty() && !fs::exists(probe, ec)) probe = probe.parent_path();
  if (probe.empty()) probe = ".";
  const fs::space_info space = fs::space(probe, ec);
  if (ec) fail(probe.string(), ": cannot read the free disk space (", ec.message(), ")");
  if (space.available < needed)
    fail(dir.string(), ": the session needs about ", needed >> 20, " MiB but the disk has ",
         space.available >> 20, " MiB free");
}

SessionResult run(const fs::path& dir, const CapturePreset& preset, const SessionInfo& info,
                  const RigProfile& rig, camera::CameraRig& cameras, SphereLights& lights,
                  const JobContext& ctx, const Log& log) {
  std::error_code ec;
  if (fs::exists(dir, ec))
    fail(dir.string(),
         ": exists (a session never writes into an existing folder; an interrupted one is "
         "finished with `skinstudio capture resume`)");
  preset.check();
  info.check();
  const int n = static_cast<int>(cameras.cameras().size());
  checkDiskSpace(dir, bytesNeeded(preset, n, static_cast<int>(preset.steps.size())));
  JournalState s;
  s.preset = preset;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& c : cameras.cameras()) {
    s.cameras.push_back({c.name, c.serial});
    list.push_back(
        {{"name", c.name}, {"serial", c.serial}, {"product", c.product}, {"port", c.port}});
  }
  s.info = {{"format", kSessionFormat},
            {"version", 1},
            {"subject", info.subject},
            {"operator", info.operatorName.empty() ? loginName() : info.operatorName},
            {"rig_profile",
             {{"source", info.rigSource.empty() ? std::string("built-in default") : info.rigSource},
              {"hash", rig.hash()},
              {"profile", rig.toJson()}}},
            {"lights", lights.port()},
            {"cameras", list},
            {"preset", preset.toJson()},
            {"software_version", SKIN_VERSION},
            {"created", utcNow()}};
  if (!info.fitHint.is_null()) s.info["fit_hint"] = info.fitHint;
  if (!dir.parent_path().empty()) fs::create_directories(dir.parent_path());
  createFolderAtomic(dir, "capture session", [&](const fs::path& tmp) {
    for (const auto& c : s.cameras) fs::create_directory(tmp / c.name);
    writeInfo(tmp, s.info, "open");
    writeFileAtomic(tmp / kJournalFile, "");
  });
  JournalWriter journal(dir / kJournalFile, false);
  journal.append({{"event", "session-open"}, {"preset", preset.name}, {"cameras", n}});
  if (log) log(concat(dir.string(), ": session of ", n, " cameras, preset ", preset.name));
  return runSteps(dir, s, journal, 0, cameras, lights, ctx, log, {});
}

SessionResult resume(const fs::path& dir, camera::CameraRig& cameras, SphereLights& lights,
                     const JobContext& ctx, const Log& log) {
  JournalWriter journal(dir / kJournalFile, false);
  JournalState s = readState(dir);
  if (s.closed) fail(dir.string(), ": already closed (", s.closedState, "); nothing to resume");
  SessionResult r;
  completeJournal(dir, s, journal, r, log);
  const int from = s.firstIncompleteStep();
  if (from < 0) {
    journal.append({{"event", "session-close"}, {"state", "complete"}});
    writeInfo(dir, s.info, "complete");
    r.dir = dir;
    r.state = "complete";
    return r;
  }
  const int remaining = static_cast<int>(s.preset.steps.size()) - from;
  checkDiskSpace(dir, bytesNeeded(s.preset, static_cast<int>(s.cameras.size()), remaining));
  journal.append({{"event", "session-resume"},
                  {"from_step", from},
                  {"light", s.preset.steps[static_cast<std::size_t>(from)].light}});
  if (log)
    log(concat(dir.string(), ": resuming from step ",
               s.preset.steps[static_cast<std::size_t>(from)].light));
  return runSteps(dir, s, journal, from, cameras, lights, ctx, log, std::move(r));
}

SessionResult close(const fs::path& dir, const Log& log) {
  JournalWriter journal(dir / kJournalFile, false);
  JournalState s = readState(dir);
  if (s.closed) fail(dir.string(), ": already closed (", s.closedState, ")");
  SessionResult r;
  r.dir = dir;
  completeJournal(dir, s, journal, r, log);
  std::vector<std::string> incomplete;
  for (std::size_t k = 0; k < s.preset.steps.size(); ++k)
    if (!s.stepComplete(static_cast<int>(k))) incomplete.push_back(s.preset.steps[k].light);
  r.state = incomplete.empty() ? "complete" : "closed";
  journal.append(
      {{"event", "session-close"}, {"state", r.state}, {"incomplete_steps", incomplete}});
  writeInfo(dir, s.info, r.state);
  return r;
}

}  // namespace session

}  // namespace skin::capture
