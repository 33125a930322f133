#include "hardware/batch/batch_unit.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <optional>
#include <thread>

#include "core/util/atomic_file.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"
#include "hardware/batch/process.h"
#include "hardware/capture/journal.h"

namespace skin::batch {

namespace fs = std::filesystem;

namespace {

constexpr const char* kRecordFormat = "skinstudio-batch-unit";
constexpr const char* kFailureFormat = "skinstudio-batch-unit-failure";
constexpr std::size_t kMaxRecordBytes = 1 << 20;

struct FileFacts {
  std::uintmax_t size = 0;
  std::int64_t mtimeNs = 0;
};

// Size and modification time (nanoseconds since 1970): what make and rsync trust to tell an
// unchanged file without reading it.
FileFacts factsOf(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) fail(p.string(), ": cannot stat (", std::strerror(errno), ")");
  return {static_cast<std::uintmax_t>(st.st_size),
          static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec};
}

nlohmann::json factsJson(const fs::path& p, const std::string& sha) {
  const FileFacts f = factsOf(p);
  return {{"sha256", sha}, {"bytes", f.size}, {"mtime_ns", f.mtimeNs}};
}

struct RecordedFile {
  std::string sha256;
  std::uintmax_t bytes = 0;
  std::int64_t mtimeNs = 0;
};

struct UnitRecord {
  nlohmann::json args;
  std::map<std::string, RecordedFile> inputs;
  RecordedFile output;
  double seconds = 0;
  long maxRssKiB = 0;
};

struct FailureRecord {
  int attempts = 0;
  std::string error;
};

RecordedFile recordedFile(const nlohmann::json& j) {
  return {j.at("sha256").get<std::string>(), jsonInteger<std::uintmax_t>(j.at("bytes"), "bytes"),
          jsonInteger<std::int64_t>(j.at("mtime_ns"), "mtime_ns")};
}

// The file still is what `recorded` describes: the same size and time, or else the same hash.
bool sameAsRecorded(const fs::path& p, const RecordedFile& recorded) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return false;
  const FileFacts f = factsOf(p);
  if (recorded.bytes != f.size) return false;
  return recorded.mtimeNs == f.mtimeNs || sha256File(p) == recorded.sha256;
}

std::string hostName() {
  char name[256] = {};
  ::gethostname(name, sizeof name - 1);
  return name;
}

std::atomic<int> gStopSignal{0};
void onUnitStopSignal(int sig) {
  gStopSignal.store(sig);  // an atomic store: safe in a signal handler
}

// SIGTERM (scancel, a killed runner), SIGINT and SIGHUP end the unit cleanly while it lives.
class StopSignals {
 public:
  StopSignals() {
    struct sigaction sa {};
    sa.sa_handler = onUnitStopSignal;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; ++i) ::sigaction(kSignals[i], &sa, &previous_[i]);
  }
  ~StopSignals() {
    for (int i = 0; i < 3; ++i) ::sigaction(kSignals[i], &previous_[i], nullptr);
  }
  static bool stopped() { return gStopSignal.load() != 0; }
  static void throwIfStopped() {
    if (stopped()) fail("stopped by signal ", gStopSignal.load());
  }

 private:
  static constexpr int kSignals[3] = {SIGTERM, SIGINT, SIGHUP};
  struct sigaction previous_[3];
};

// A private folder on node-local disk, removed with everything in it when the unit ends.
class TemporaryFolder {
 public:
  TemporaryFolder() {
    const char* base = std::getenv("TMPDIR");
    std::string pattern = std::string(base && *base ? base : "/tmp") + "/skinstudio-unit-XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr)
      fail(pattern, ": cannot create a temporary folder (", std::strerror(errno), ")");
    path_ = pattern;
  }
  ~TemporaryFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

bool hasFault(const std::string& faults, const std::string& kind, const std::string& id) {
  const std::string want = kind + ":" + id;
  std::size_t at = 0;
  while (at <= faults.size()) {
    const std::size_t comma = std::min(faults.find(',', at), faults.size());
    if (faults.substr(at, comma - at) == want) return true;
    at = comma + 1;
  }
  return false;
}

// A record that is missing, too large, not JSON, of another format or version, or with any key
// missing or of the wrong type reads as none (the unit is not done).
std::optional<nlohmann::json> readRecord(const fs::path& p, const char* format) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  try {
    nlohmann::json j = readJsonFile(p, kMaxRecordBytes);
    if (!j.is_object() || j.at("format") != format || j.at("version") != 1) return std::nullopt;
    return j;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::optional<UnitRecord> readUnitRecord(const fs::path& p) {
  const auto j = readRecord(p, kRecordFormat);
  if (!j) return std::nullopt;
  try {
    UnitRecord r;
    r.args = j->at("args");
    for (const auto& [path, facts] : j->at("inputs").items()) r.inputs[path] = recordedFile(facts);
    r.output = recordedFile(j->at("output"));
    r.seconds = j->at("seconds").get<double>();
    r.maxRssKiB = jsonInteger<long>(j->at("max_rss_kib"), "max_rss_kib", 0);
    if (!std::isfinite(r.seconds) || r.seconds < 0) return std::nullopt;
    return r;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::optional<FailureRecord> readFailureRecord(const fs::path& p) {
  const auto j = readRecord(p, kFailureFormat);
  if (!j) return std::nullopt;
  try {
    return FailureRecord{jsonInteger<int>(j->at("attempts"), "attempts", 0, 1000000),
                         j->at("error").get<std::string>()};
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

int failedAttempts(const Plan& plan, const PlanUnit& u) {
  const auto f = readFailureRecord(unitFailurePath(plan, u));
  return f ? f->attempts : 0;
}

}  // namespace

void recordUnitFailure(const Plan& plan, const PlanUnit& u, int exitCode,
                       const std::string& error) {
  const fs::path p = unitFailurePath(plan, u);
  fs::create_directories(p.parent_path());
  writeFileAtomic(p, jsonText(nlohmann::json{{"format", kFailureFormat},
                                             {"version", 1},
                                             {"unit", u.id},
                                             {"attempts", failedAttempts(plan, u) + 1},
                                             {"exit_code", exitCode},
                                             {"error", error},
                                             {"host", hostName()},
                                             {"time", capture::utcNow()}},
                              1));
}

namespace {

// Copies the finished output next to its target and renames it into place (the target's folder
// may be on another file system than the node-local temporary folder). The session's batch
// folder is the plan's: an earlier output there is replaced.
void installOutput(const fs::path& made, const fs::path& target) {
  std::error_code ec;
  fs::create_directories(target.parent_path());
  requireWritableTarget(target);
  const fs::path tmp = temporarySiblingPath(target);
  try {
    fs::copy_file(made, tmp);
  } catch (const fs::filesystem_error& e) {
    fs::remove(tmp, ec);
    fail(target.string(), ": cannot copy the output into place (", e.code().message(), ")");
  }
  commitTemporaryFile(tmp, target);
}

// Waits as the "hold" fault asks: until stopped, at most 10 minutes.
void holdUntilStopped() {
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(10);
  while (!StopSignals::stopped() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

}  // namespace

const char* unitStateName(UnitState s) {
  switch (s) {
    case UnitState::Done:
      return "done";
    case UnitState::Stale:
      return "stale";
    case UnitState::Failed:
      return "failed";
    case UnitState::Waiting:
      return "waiting";
    case UnitState::Ready:
      return "ready";
  }
  return "?";
}

fs::path unitRecordPath(const Plan& plan, const PlanUnit& u) {
  const fs::path out = plan.outputPath(u);
  return out.parent_path() / ".units" / (out.filename().string() + ".json");
}

fs::path unitFailurePath(const Plan& plan, const PlanUnit& u) {
  const fs::path out = plan.outputPath(u);
  return out.parent_path() / ".units" / (out.filename().string() + ".failed.json");
}

UnitDiskState unitDiskState(const Plan& plan, const PlanUnit& u) {
  UnitDiskState s;
  if (const auto failure = readFailureRecord(unitFailurePath(plan, u))) {
    s.state = UnitState::Failed;
    s.attempts = failure->attempts;
    s.why = failure->error;
  }
  const auto record = readUnitRecord(unitRecordPath(plan, u));
  if (!record) return s;
  const fs::path dir = plan.sessionPath(u);
  std::string changed;
  if (record->args != nlohmann::json(u.args)) changed = "the plan's command line";
  for (const auto& in : u.inputs) {
    if (!changed.empty()) break;
    const auto r = record->inputs.find(in.path);
    if (r == record->inputs.end() || (!in.sha256.empty() && r->second.sha256 != in.sha256) ||
        !sameAsRecorded(dir / in.path, r->second))
      changed = in.path;
  }
  if (changed.empty() && !sameAsRecorded(dir / u.output, record->output)) changed = u.output;
  if (!changed.empty()) {
    s.state = UnitState::Stale;
    s.why = changed + " changed since the unit ran";
    return s;
  }
  s.state = UnitState::Done;
  s.why.clear();
  s.seconds = record->seconds;
  s.maxRssKiB = record->maxRssKiB;
  s.sha256 = record->output.sha256;
  return s;
}

void checkUnitInputs(const Plan& plan, const PlanUnit& u) {
  const fs::path dir = plan.sessionPath(u);
  for (const auto& in : u.inputs) {
    const fs::path p = dir / in.path;
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) fail(p.string(), ": missing (an input of unit ", u.id, ")");
    if (!in.sha256.empty()) {
      const std::string now = sha256File(p);
      if (now != in.sha256)
        fail(p.string(), ": changed since the plan was made (SHA-256 ", now.substr(0, 12),
             "…, the plan has ", in.sha256.substr(0, 12), "…): make the plan again");
    } else {
      const UnitDiskState producer = unitDiskState(plan, plan.unit(in.from));
      if (producer.state != UnitState::Done || producer.sha256 != sha256File(p))
        fail(p.string(), ": is not the recorded output of unit ", in.from, " (",
             unitStateName(producer.state), "): run that unit first");
    }
  }
}

UnitRunResult runUnit(const Plan& plan, const PlanUnit& u, const UnitRunOptions& o) {
  StopSignals signals;
  const UnitDiskState before = unitDiskState(plan, u);
  UnitRunResult r;
  r.output = plan.outputPath(u).string();
  if (before.state == UnitState::Done && !o.force) {
    r.skipped = true;
    r.sha256 = before.sha256;
    return r;
  }
  try {
    checkUnitInputs(plan, u);
  } catch (const Error& e) {
    recordUnitFailure(plan, u, 1, e.what());  // what `batch status` shows
    throw;
  }
  const char* envFaults = std::getenv("SKINSTUDIO_BATCH_FAULT");
  const std::string faults = !o.faults.empty() ? o.faults : envFaults ? envFaults : "";
  if (hasFault(faults, "fail-once", u.id) && before.attempts == 0) {
    recordUnitFailure(plan, u, 1, "injected fault (fail-once)");
    fail("unit ", u.id, ": injected fault (fail-once)");
  }
  // What the command reads, as it is when it starts (what the record will say it was made from).
  nlohmann::json inputs = nlohmann::json::object();
  for (const auto& in : u.inputs) {
    const fs::path path = plan.sessionPath(u) / in.path;
    inputs[in.path] = factsJson(path, sha256File(path));
  }
  TemporaryFolder tmp;
  const fs::path made = tmp.path() / plan.outputPath(u).filename();
  ProcessSpec spec;
  spec.argv = {(o.executable.empty() ? thisExecutable() : o.executable).string()};
  for (const auto& a : u.args) spec.argv.push_back(a == kOutputPlaceholder ? made.string() : a);
  spec.cwd = plan.sessionPath(u);
  spec.stop = [] { return StopSignals::stopped(); };
  spec.captureOutput = true;  // passed on below, and its error line goes into the failure record
  const ProcessResult p = runProcess(spec);
  std::fwrite(p.err.data(), 1, p.err.size(), stderr);
  StopSignals::throwIfStopped();
  std::error_code ec;
  if (p.exitCode != 0 || !fs::is_regular_file(made, ec)) {
    const std::string why = p.exitCode != 0
                                ? concat("exit status ", p.exitCode, ": ", lastLineOf(p.err))
                                : "the command wrote no output";
    recordUnitFailure(plan, u, p.exitCode, why);
    fail("unit ", u.id, ": ", why);
  }
  if (hasFault(faults, "hold", u.id)) holdUntilStopped();
  StopSignals::throwIfStopped();
  // From here the unit finishes: the output and its record are written before a signal counts.
  r.sha256 = sha256File(made);
  installOutput(made, plan.outputPath(u));
  r.seconds = p.seconds;
  r.maxRssKiB = p.maxRssKiB;
  const fs::path record = unitRecordPath(plan, u);
  fs::create_directories(record.parent_path());
  writeFileAtomic(record,
                  jsonText(nlohmann::json{{"format", kRecordFormat},
                                          {"version", 1},
                                          {"unit", u.id},
                                          {"args", u.args},
                                          {"inputs", inputs},
                                          {"output", factsJson(plan.outputPath(u), r.sha256)},
                                          {"seconds", p.seconds},
                                          {"max_rss_kib", p.maxRssKiB},
                                          {"host", hostName()},
                                          {"finished", capture::utcNow()}},
                           1));
  fs::remove(unitFailurePath(plan, u), ec);
  return r;
}

}  // namespace skin::batch
