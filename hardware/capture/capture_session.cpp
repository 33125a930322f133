#include "hardware/capture/capture_session.h"

#include <fcntl.h>
#include <pwd.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "core/io/image_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin::capture {

namespace {

namespace fs = std::filesystem;
constexpr const char* kSessionFormat = "skinstudio-capture-session";
constexpr const char* kInfoFile = "session.json";
constexpr const char* kJournalFile = "journal.jsonl";

std::string utcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[96];
  std::snprintf(text, sizeof text, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return text;
}

std::string loginName() {
  if (const char* user = std::getenv("USER"); user && *user) return user;
  if (const passwd* pw = ::getpwuid(::getuid())) return pw->pw_name;
  return "unknown";
}

std::string lowerExtension(const std::string& name) {
  const auto dot = name.rfind('.');
  std::string ext = dot == std::string::npos ? std::string(".bin") : name.substr(dot);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::string shotFileName(const std::string& camera, const std::string& light, int shot,
                         const std::string& ext) {
  char number[16];
  std::snprintf(number, sizeof number, "%04d", shot);
  return concat(camera, "/", camera, "_", light, "_", number, ext);
}

bool isTemporaryName(const std::string& name) {
  return !name.empty() && name[0] == '.' && name.find(".tmp") != std::string::npos;
}

// The append-only journal: one JSON object per line, each synced before append() returns, under
// an exclusive lock that a crashed writer's death releases.
class Journal {
 public:
  Journal(const fs::path& path, bool create) : path_(path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC | (create ? O_CREAT : 0), 0644);
    if (fd_ < 0) fail(path.string(), ": ", std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      fail(path.parent_path().string(),
           ": the session is in use by another skinstudio (its journal is locked)");
    }
  }
  ~Journal() { ::close(fd_); }
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  void append(nlohmann::json event) {
    std::lock_guard lock(mutex_);
    event["t"] = utcNow();
    writeAll(jsonText(event) + "\n");
  }
  // A torn last line (a crash mid-write) is ended so that the next record starts a line.
  void endTornLine() { writeAll("\n"); }

 private:
  void writeAll(const std::string& line) {
    std::size_t done = 0;
    while (done < line.size()) {
      const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) fail(path_.string(), ": journal write failed: ", std::strerror(errno));
      done += static_cast<std::size_t>(n);
    }
    if (::fdatasync(fd_) != 0)
      fail(path_.string(), ": journal sync failed: ", std::strerror(errno));
  }
  fs::path path_;
  int fd_ = -1;
  std::mutex mutex_;
};

// Whether another process holds the session's journal lock.
bool journalLocked(const fs::path& journal) {
  const int fd = ::open(journal.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = ::flock(fd, LOCK_SH | LOCK_NB) != 0;
  ::close(fd);
  return locked;
}

struct SessionCamera {
  std::string name, serial;
};

// What the journal says, folded: files by path, shots by step, the close record.
struct JournalState {
  nlohmann::json info;  // session.json
  CapturePreset preset;
  std::vector<SessionCamera> cameras;
  std::vector<nlohmann::json> events;
  std::map<std::string, nlohmann::json> files;  // relative path → its file record
  std::map<int, int> latestShot;                // step → the latest shot begun for it
  int lastShot = 0;
  bool closed = false;
  std::string closedState;
  bool tornTail = false;  // the last line is incomplete (not yet repaired)
  std::vector<Problem> problems;

  int cameraIndexBySerial(const std::string& serial) const {
    for (std::size_t i = 0; i < cameras.size(); ++i)
      if (cameras[i].serial == serial) return static_cast<int>(i);
    return -1;
  }
  // Files of (step, shot) per camera.
  int filesOf(int step, int shot, const std::string& serial) const {
    int n = 0;
    for (const auto& [path, f] : files)
      if (f.value("step", -1) == step && f.value("shot", -1) == shot &&
          f.value("serial", "") == serial)
        ++n;
    return n;
  }
  bool stepComplete(int step) const {
    const auto it = latestShot.find(step);
    if (it == latestShot.end()) return false;
    for (const auto& c : cameras)
      if (filesOf(step, it->second, c.serial) < preset.filesPerCamera) return false;
    return true;
  }
  int firstIncompleteStep() const {
    for (std::size_t k = 0; k < preset.steps.size(); ++k)
      if (!stepComplete(static_cast<int>(k))) return static_cast<int>(k);
    return -1;
  }
};

// A camera name from session.json names a folder inside the session: one plain path component
// ("../escape" would make resume --close delete files in a sibling folder).
void requirePlainName(const std::string& name, const fs::path& file) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos ||
      name.find('\0') != std::string::npos)
    fail(file.string(), ": camera name '", name, "' is not a plain folder name inside the session");
}

// A path from the journal: relative and inside the session (an absolute path or a ".." would let
// verify read, and close remove, files elsewhere).
bool insideSession(const std::string& rel) {
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute()) return false;
  for (const auto& part : p)
    if (part == ".." || part == "." || part.empty()) return false;
  return true;
}

// Applies one journal record to the state; false (with a problem recorded) for a record that
// must not be applied. nlohmann exceptions (a value of the wrong type) propagate to the caller.
bool applyJournalRecord(JournalState& s, const nlohmann::json& e, int lineNumber) {
  const std::string event = e.value("event", "");
  if (event == "step-begin") {
    const int step = e.value("step", -1), shot = e.value("shot", 0);
    s.latestShot[step] = std::max(s.latestShot[step], shot);
    s.lastShot = std::max(s.lastShot, shot);
  } else if (event == "file") {
    const std::string path = e.value("path", "");
    if (!insideSession(path)) {
      s.problems.push_back({"error", "journal", kJournalFile,
                            concat("line ", lineNumber, ": path '", path,
                                   "' is not a relative path inside the session")});
      return false;
    }
    s.files[path] = e;
    const int step = e.value("step", -1), shot = e.value("shot", 0);
    s.latestShot[step] = std::max(s.latestShot[step], shot);
    s.lastShot = std::max(s.lastShot, shot);
  } else if (event == "session-close") {
    s.closed = true;
    s.closedState = e.value("state", "closed");
  }
  return true;
}

JournalState readState(const fs::path& dir) {
  JournalState s;
  const fs::path infoFile = dir / kInfoFile;
  s.info = readJsonFile(infoFile);
  interpretJson(infoFile.string(), [&] {
    if (!s.info.is_object()) fail("a session file is a JSON object");
    if (s.info.value("format", "") != kSessionFormat)
      fail("'format': expected \"", kSessionFormat, "\"");
    if (s.info.value("version", 0) != 1) fail("'version': this build reads version 1");
    s.preset = CapturePreset::fromJson(s.info.at("preset"), infoFile.string() + " preset");
    for (const auto& c : s.info.at("cameras")) {
      s.cameras.push_back({c.at("name").get<std::string>(), c.at("serial").get<std::string>()});
      requirePlainName(s.cameras.back().name, infoFile);
    }
  });
  const std::string text = readTextFile(dir / kJournalFile, kMaxTableFileBytes);
  s.tornTail = !text.empty() && text.back() != '\n';
  std::size_t start = 0;
  int lineNumber = 0;
  int pendingBadLine = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    ++lineNumber;
    if (line.empty()) continue;
    nlohmann::json e;
    try {
      e = parseJson(line, kJournalFile);
      if (!e.is_object()) fail("not an object");
    } catch (const Error&) {
      if (pendingBadLine)
        s.problems.push_back({"error", "journal", kJournalFile,
                              concat("line ", pendingBadLine, " is not a journal record")});
      pendingBadLine = lineNumber;
      continue;
    }
    try {
      const std::string event = e.value("event", "");
      if (pendingBadLine && !(event == "journal-repaired" && e.value("line", 0) == pendingBadLine))
        s.problems.push_back({"error", "journal", kJournalFile,
                              concat("line ", pendingBadLine, " is not a journal record")});
      pendingBadLine = 0;
      if (!applyJournalRecord(s, e, lineNumber)) continue;
    } catch (const nlohmann::json::exception& x) {
      // A record of the right shape with a value of the wrong type: reported, not applied.
      s.problems.push_back({"error", "journal", kJournalFile,
                            concat("line ", lineNumber, ": ", jsonErrorMessage(x))});
      continue;
    }
    s.events.push_back(std::move(e));
  }
  if (pendingBadLine && !s.tornTail)
    s.problems.push_back({"error", "journal", kJournalFile,
                          concat("line ", pendingBadLine, " is not a journal record")});
  return s;
}

void writeInfo(const fs::path& dir, nlohmann::json info, const std::string& state) {
  info["state"] = state;
  info["updated"] = utcNow();
  writeFileAtomic(dir / kInfoFile, jsonText(info, 2) + "\n");
}

// Test hook (docs/hardware.md "Fault injection"): the process kills itself after this many files
// are on disk and before the last one is journaled — the worst moment for a crash.
int killAfterFiles() {
  const char* v = std::getenv("SKINSTUDIO_FAULT_KILL_AFTER_FILES");
  return v && *v ? std::atoi(v) : 0;
}

// Finds what a crash left: partial downloads (removed) and files renamed into place but not
// journaled (hashed and journaled as recovered).
void completeJournal(const fs::path& dir, JournalState& s, Journal& journal, SessionResult& r,
                     const CaptureSession::Log& log) {
  if (s.tornTail) {
    int lines = 0;
    {
      std::ifstream in(dir / kJournalFile, std::ios::binary);
      for (std::string l; std::getline(in, l);) ++lines;
    }
    journal.endTornLine();
    journal.append({{"event", "journal-repaired"}, {"line", lines}});
    s.tornTail = false;
  }
  for (const auto& c : s.cameras) {
    std::error_code ec;
    if (!fs::is_directory(dir / c.name, ec)) continue;
    std::vector<fs::path> entries;
    for (const auto& e : fs::directory_iterator(dir / c.name, ec)) entries.push_back(e.path());
    std::sort(entries.begin(), entries.end());
    for (const auto& p : entries) {
      const std::string name = p.filename().string();
      const std::string rel = c.name + "/" + name;
      if (isTemporaryName(name)) {
        fs::remove(p, ec);
        journal.append({{"event", "removed-partial"}, {"path", rel}});
        r.removedPartials.push_back(rel);
        if (log) log(concat("removed the partial download ", rel));
        continue;
      }
      if (s.files.count(rel)) continue;
      // <camera>_<light>_<shot>.<ext>: tokens hold no '_', so split from the right.
      const std::string stem = p.stem().string();
      const auto b = stem.rfind('_');
      const auto a = b == std::string::npos || b == 0 ? std::string::npos : stem.rfind('_', b - 1);
      if (a == std::string::npos || stem.substr(0, a) != c.name) continue;  // reported by verify
      const std::string light = stem.substr(a + 1, b - a - 1);
      const int step = s.preset.stepIndex(light);
      const int shot = std::atoi(stem.substr(b + 1).c_str());
      if (step < 0 || shot <= 0) continue;
      nlohmann::json f = {{"event", "file"},
                          {"step", step},
                          {"light", light},
                          {"shot", shot},
                          {"camera", c.name},
                          {"serial", c.serial},
                          {"path", rel},
                          {"bytes", fs::file_size(p)},
                          {"sha256", sha256File(p)},
                          {"recovered", true}};
      journal.append(f);
      s.files[rel] = f;
      s.latestShot[step] = std::max(s.latestShot[step], shot);
      s.lastShot = std::max(s.lastShot, shot);
      r.recovered.push_back(rel);
      if (log) log(concat("recovered ", rel, " (on disk, not yet journaled)"));
    }
  }
}

// What the download callbacks share with the step: a camera's download can outlive the step that
// started it (the watchdog gives up on a hung call), and a late file must not be journaled after
// the step is over — it stays on disk unjournaled, which verify reports and resume recovers.
struct FileSink {
  std::mutex mutex;
  Journal* journal = nullptr;          // null once the step is over
  std::vector<SessionCamera> cameras;  // the session's cameras by rig index
  fs::path dir;
  int killAfter = 0, filesSeen = 0;
};

// Runs steps [from, end) of the preset; the journal is open and locked.
SessionResult runSteps(const fs::path& dir, JournalState& s, Journal& journal, int from,
                       camera::CameraRig& cameras, SphereLights& lights, const JobContext& ctx,
                       const CaptureSession::Log& log, SessionResult r) {
  r.dir = dir;
  // The session's camera names by rig index (the file-name token), matched by serial.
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
  const int steps = static_cast<int>(s.preset.steps.size());
  const int n = static_cast<int>(byRigIndex.size());
  auto sink = std::make_shared<FileSink>();
  sink->cameras = byRigIndex;
  sink->dir = dir;
  sink->killAfter = killAfterFiles();
  std::vector<std::vector<fs::path>> stepFiles;  // for the exposure checks after the last step
  try {
    for (int k = from; k < steps; ++k) {
      if (ctx.cancelled()) throw Cancelled();
      const CaptureStep& step = s.preset.steps[static_cast<std::size_t>(k)];
      const int shot = ++s.lastShot;
      s.latestShot[k] = shot;
      journal.append({{"event", "step-begin"}, {"step", k}, {"light", step.light}, {"shot", shot}});
      if (!step.prompt.empty()) {
        if (log) log(concat(step.light, ": ", step.prompt));
        journal.append({{"event", "prompt"}, {"step", k}, {"text", step.prompt}});
      }
      camera::CaptureOptions o;
      o.filesPerCamera = s.preset.filesPerCamera;
      o.fileName = [sink, light = step.light, shot](int camera, const std::string& onCard) {
        return shotFileName(sink->cameras[static_cast<std::size_t>(camera)].name, light, shot,
                            lowerExtension(onCard));
      };
      {
        std::lock_guard lock(sink->mutex);
        sink->journal = &journal;
      }
      o.onFile = [sink, k, shot, light = step.light](int camera, const camera::DownloadedFile& f) {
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
      if (s.preset.trigger == "hardware") {
        o.fire = [&lights, setting = step.setting, n, settle = s.preset.settleMs] {
          return lights.fire(setting, n, settle);
        };
      } else {
        lights.show(step.setting);
        journal.append({{"event", "lights"}, {"step", k}, {"light", step.setting.describe()}});
        std::this_thread::sleep_for(std::chrono::milliseconds(s.preset.settleMs));
      }
      if (ctx.cancelled()) throw Cancelled();  // before the shutters: nothing half-fired
      JobContext sub = ctx;
      const double base = static_cast<double>(k - from) / (steps - from);
      const double span = 1.0 / (steps - from);
      sub.stage = concat("capturing ", step.light);
      if (ctx.progress)
        sub.progress = [&ctx, base, span](double f, const std::string& stage) {
          ctx.progress(base + span * 0.9 * f, stage);
        };
      const camera::CaptureReport report = [&] {
        struct EndOfStep {  // also when capture throws
          FileSink& sink;
          ~EndOfStep() {
            std::lock_guard lock(sink.mutex);
            sink.journal = nullptr;
          }
        } end{*sink};
        return cameras.capture(dir, o, sub);
      }();
      StepResult sr;
      sr.step = k;
      sr.light = step.light;
      sr.shot = shot;
      sr.spreadS = report.spreadS;
      sr.seconds = report.seconds;
      std::vector<fs::path> files;
      for (std::size_t i = 0; i < report.cameras.size(); ++i) {
        const auto& c = report.cameras[i];
        for (const auto& f : c.files) files.push_back(f.path);
        if (!c.error.empty() || static_cast<int>(c.files.size()) < s.preset.filesPerCamera) {
          const std::string why = c.error.empty() ? std::string("files missing") : c.error;
          sr.failures.push_back(byRigIndex[i].name + ": " + why);
          journal.append({{"event", "camera-failed"},
                          {"step", k},
                          {"shot", shot},
                          {"camera", byRigIndex[i].name},
                          {"serial", byRigIndex[i].serial},
                          {"error", why}});
        }
      }
      stepFiles.push_back(files);
      sr.complete = sr.failures.empty();
      journal.append({{"event", "step-end"},
                      {"step", k},
                      {"light", step.light},
                      {"shot", shot},
                      {"complete", sr.complete},
                      {"spread_s", sr.spreadS},
                      {"seconds", sr.seconds}});
      ctx.report(base + span);
      r.steps.push_back(sr);
      if (!sr.complete) {
        std::string why;
        for (const auto& f : sr.failures) why += (why.empty() ? "" : "; ") + f;
        r.interruption = concat("step ", step.light, " (shot ", shot, "): ", why);
        break;
      }
    }
    lights.off();
    journal.append({{"event", "lights-off"}});
    // Exposure sanity per camera and light, on all cores — after the last light, so that the
    // two shots of the protocol follow each other as closely as the cameras allow.
    for (std::size_t k = 0; k < r.steps.size() && k < stepFiles.size(); ++k) {
      StepResult& sr = r.steps[k];
      const std::vector<fs::path>& files = stepFiles[k];
      sr.exposure.resize(files.size());
      JobContext checks;
      checks.threads = ctx.threads;
      parallelFor(
          files.size(),
          [&](std::size_t b, std::size_t e) {
            for (std::size_t i = b; i < e; ++i) {
              sr.exposure[i] = checkExposure(files[i], s.preset.exposure);
              sr.exposure[i].path = fs::relative(files[i], dir).string();
            }
          },
          checks, 1);
      for (const auto& x : sr.exposure) {
        nlohmann::json e = x.toJson();
        e["event"] = "exposure";
        journal.append(e);
        if (!x.problem.empty() && log) log(x.path + ": " + x.problem);
      }
    }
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

nlohmann::json ExposureCheck::toJson() const {
  nlohmann::json j = {{"path", path}, {"clipped_fraction", clippedFraction}, {"p99", p99}};
  if (!problem.empty()) j["problem"] = problem;
  return j;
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

ExposureCheck checkExposure(const fs::path& file, const ExposureLimits& limits) {
  ExposureCheck x;
  x.path = file.string();
  Image image;
  try {
    image = readImage(file);
  } catch (const Error& e) {
    x.problem = concat("unreadable: ", e.what());
    return x;
  }
  const std::size_t n = image.pixelCount();
  if (n == 0) {
    x.problem = "empty image";
    return x;
  }
  std::vector<float> brightest(n);
  std::size_t clipped = 0;
  const int channels = std::min(image.channels, 3);
  for (std::size_t p = 0; p < n; ++p) {
    float m = 0;
    for (int c = 0; c < channels; ++c) m = std::max(m, image.at(p, c));
    brightest[p] = m;
    if (m >= 0.998f) ++clipped;
  }
  const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(n - 1));
  std::nth_element(brightest.begin(), brightest.begin() + static_cast<std::ptrdiff_t>(k),
                   brightest.end());
  x.p99 = brightest[k];
  x.clippedFraction = static_cast<double>(clipped) / static_cast<double>(n);
  if (x.clippedFraction > limits.maxClippedFraction)
    x.problem = concat("clipped: ", x.clippedFraction * 100, " % of pixels at full scale (limit ",
                       limits.maxClippedFraction * 100, " %)");
  else if (x.p99 < limits.minP99)
    x.problem = concat("underexposed: the 99th percentile is ", x.p99 * 100,
                       " % of full scale (limit ", limits.minP99 * 100, " %)");
  return x;
}

std::uintmax_t CaptureSession::bytesNeeded(const CapturePreset& preset, int cameras, int steps) {
  const double bytes = preset.expectedFileMiB * 1048576.0 * preset.filesPerCamera * cameras * steps;
  return static_cast<std::uintmax_t>(bytes * 1.1) + (1u << 20);  // headroom for the journal
}

void CaptureSession::checkDiskSpace(const fs::path& dir, std::uintmax_t needed) {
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

SessionResult CaptureSession::run(const fs::path& dir, const CapturePreset& preset,
                                  const SessionInfo& info, const RigProfile& rig,
                                  camera::CameraRig& cameras, SphereLights& lights,
                                  const JobContext& ctx, const Log& log) {
  std::error_code ec;
  if (fs::exists(dir, ec))
    fail(dir.string(),
         ": exists (a session never writes into an existing folder; an interrupted one is "
         "finished with `skinstudio capture resume`)");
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
  Journal journal(dir / kJournalFile, false);
  journal.append({{"event", "session-open"}, {"preset", preset.name}, {"cameras", n}});
  if (log) log(concat(dir.string(), ": session of ", n, " cameras, preset ", preset.name));
  return runSteps(dir, s, journal, 0, cameras, lights, ctx, log, {});
}

SessionResult CaptureSession::resume(const fs::path& dir, camera::CameraRig& cameras,
                                     SphereLights& lights, const JobContext& ctx, const Log& log) {
  Journal journal(dir / kJournalFile, false);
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

SessionResult CaptureSession::close(const fs::path& dir, const Log& log) {
  Journal journal(dir / kJournalFile, false);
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

VerifyReport CaptureSession::verify(const fs::path& dir, const JobContext& ctx) {
  VerifyReport v;
  v.dir = dir;
  JournalState s;
  try {
    s = readState(dir);
  } catch (const Error& e) {
    v.state = "unreadable";
    v.problems.push_back({"error", "state", "", e.what()});
    return v;
  }
  v.problems = s.problems;
  const bool inUse = journalLocked(dir / kJournalFile);
  v.state = inUse ? "in-use" : s.closed ? s.closedState : "interrupted";
  if (s.tornTail)
    v.problems.push_back({"error", "journal", kJournalFile,
                          "the last line is incomplete (a crash mid-write): resume or close"});
  // Every journaled file: present, its size, its SHA-256 (all cores).
  std::vector<std::pair<std::string, nlohmann::json>> files(s.files.begin(), s.files.end());
  std::vector<std::string> found(files.size());
  parallelFor(
      files.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
          const fs::path p = dir / files[i].first;
          std::error_code ec;
          if (!fs::exists(p, ec)) {
            found[i] = "missing";
          } else if (fs::file_size(p, ec) != files[i].second.value("bytes", std::uintmax_t(0))) {
            found[i] = concat("size: ", fs::file_size(p, ec), " bytes, the journal says ",
                              files[i].second.value("bytes", std::uintmax_t(0)));
          } else if (sha256File(p) != files[i].second.value("sha256", "")) {
            found[i] = "checksum: the SHA-256 differs from the journal's";
          }
        }
      },
      ctx, 1);
  v.files = static_cast<int>(files.size());
  for (std::size_t i = 0; i < files.size(); ++i)
    if (!found[i].empty()) {
      const std::string kind = found[i].substr(0, found[i].find(':'));
      v.problems.push_back({"error", kind, files[i].first, found[i]});
    }
  // Files the journal does not know, and partial downloads.
  for (const auto& c : s.cameras) {
    std::error_code ec;
    if (!fs::is_directory(dir / c.name, ec)) {
      v.problems.push_back({"error", "missing", c.name, "the camera's folder is missing"});
      continue;
    }
    for (const auto& e : fs::directory_iterator(dir / c.name, ec)) {
      const std::string name = e.path().filename().string();
      const std::string rel = c.name + "/" + name;
      if (isTemporaryName(name))
        v.problems.push_back({"error", "partial", rel, "a partial download: resume or close"});
      else if (!s.files.count(rel))
        v.problems.push_back({"error", "unjournaled", rel, "not in the journal"});
    }
  }
  for (std::size_t k = 0; k < s.preset.steps.size(); ++k)
    if (!s.stepComplete(static_cast<int>(k))) {
      std::string missing;
      const auto it = s.latestShot.find(static_cast<int>(k));
      for (const auto& c : s.cameras)
        if (it == s.latestShot.end() ||
            s.filesOf(static_cast<int>(k), it->second, c.serial) < s.preset.filesPerCamera)
          missing += (missing.empty() ? "" : ", ") + c.name;
      v.problems.push_back({s.closed ? "warning" : "error", "step", "",
                            concat("step ", s.preset.steps[k].light, ": no files from ", missing)});
    }
  for (const auto& e : s.events)
    if (e.value("event", "") == "exposure" && e.contains("problem"))
      v.problems.push_back(
          {"warning", "exposure", e.value("path", ""), e["problem"].get<std::string>()});
  if (!s.closed && !inUse)
    v.problems.push_back({"error", "state", "",
                          "interrupted: `skinstudio capture resume` finishes it, "
                          "`capture resume --close` closes it"});
  return v;
}

std::vector<fs::path> CaptureSession::interrupted(const fs::path& parent) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(parent, ec)) {
    if (!e.is_directory(ec) || !fs::exists(e.path() / kInfoFile, ec)) continue;
    try {
      const JournalState s = readState(e.path());
      if (!s.closed && !journalLocked(e.path() / kJournalFile)) out.push_back(e.path());
    } catch (const Error&) {
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string CaptureSession::stateOf(const fs::path& dir) {
  const JournalState s = readState(dir);
  if (s.closed) return s.closedState;
  return journalLocked(dir / kJournalFile) ? "in-use" : "interrupted";
}

nlohmann::json CaptureSession::readInfo(const fs::path& dir) {
  return readState(dir).info;
}

std::vector<ViewPair> CaptureSession::viewPairs(const fs::path& dir) {
  const JournalState s = readState(dir);
  const int broadband = [&] {
    for (std::size_t k = 0; k < s.preset.steps.size(); ++k)
      if (s.preset.steps[k].role == "broadband") return static_cast<int>(k);
    return -1;
  }();
  const int blue = [&] {
    for (std::size_t k = 0; k < s.preset.steps.size(); ++k)
      if (s.preset.steps[k].role == "blue-mix") return static_cast<int>(k);
    return -1;
  }();
  if (broadband < 0 || blue < 0)
    fail(dir.string(), ": the session's preset has no broadband and blue-mix pair to fit");
  if (!s.stepComplete(broadband) || !s.stepComplete(blue))
    fail(dir.string(), ": the broadband and blue-mix shots are not complete on every camera");
  // A camera's file for a step's latest shot; the linear one (TIFF) when it also wrote a JPEG.
  auto fileOf = [&](int step, const std::string& serial) {
    fs::path best;
    for (const auto& [path, f] : s.files)
      if (f.value("step", -1) == step && f.value("shot", -1) == s.latestShot.at(step) &&
          f.value("serial", "") == serial)
        if (best.empty() || lowerExtension(path) != ".jpg") best = dir / path;
    return best;
  };
  std::vector<ViewPair> out;
  for (const auto& c : s.cameras)
    out.push_back({c.name, c.serial, fileOf(broadband, c.serial), fileOf(blue, c.serial)});
  return out;
}

}  // namespace skin::capture
