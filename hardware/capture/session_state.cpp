#include "hardware/capture/session_state.h"

#include <algorithm>
#include <cstdlib>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/file_read.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin::capture::detail {

namespace fs = std::filesystem;

int JournalState::cameraIndexBySerial(const std::string& serial) const {
  for (std::size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].serial == serial) return static_cast<int>(i);
  return -1;
}

int JournalState::filesOf(int step, int shot, const std::string& serial) const {
  int n = 0;
  for (const auto& [path, f] : files)
    if (f.value("step", -1) == step && f.value("shot", -1) == shot &&
        f.value("serial", "") == serial)
      ++n;
  return n;
}

bool JournalState::stepComplete(int step) const {
  const auto it = latestShot.find(step);
  if (it == latestShot.end()) return false;
  for (const auto& c : cameras)
    if (filesOf(step, it->second, c.serial) < preset.filesPerCamera) return false;
  return true;
}

int JournalState::firstIncompleteStep() const {
  for (std::size_t k = 0; k < preset.steps.size(); ++k)
    if (!stepComplete(static_cast<int>(k))) return static_cast<int>(k);
  return -1;
}

namespace {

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

void badLine(JournalState& s, int line) {
  s.problems.push_back(
      {"error", "journal", kJournalFile, concat("line ", line, " is not a journal record")});
}

}  // namespace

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
  JournalText text = parseJournal(readTextFile(dir / kJournalFile, kMaxTableFileBytes));
  s.tornTail = text.tornTail;
  if (s.tornTail) s.tornLine = text.lines.back().number;  // a torn tail is never an empty line
  // A line that is not a record is damage unless it is the torn last line, or the line a
  // journal-repaired record right after it names.
  int pendingBadLine = 0;
  for (JournalLine& l : text.lines) {
    if (l.record.is_null()) {
      if (pendingBadLine) badLine(s, pendingBadLine);
      pendingBadLine = l.number;
      continue;
    }
    try {
      const std::string event = l.record.value("event", "");
      if (pendingBadLine &&
          !(event == "journal-repaired" && l.record.value("line", 0) == pendingBadLine))
        badLine(s, pendingBadLine);
      pendingBadLine = 0;
      if (!applyJournalRecord(s, l.record, l.number)) continue;
    } catch (const nlohmann::json::exception& x) {
      // A record of the right shape with a value of the wrong type: reported, not applied.
      s.problems.push_back(
          {"error", "journal", kJournalFile, concat("line ", l.number, ": ", jsonErrorMessage(x))});
      continue;
    }
    s.events.push_back(std::move(l.record));
  }
  if (pendingBadLine && !s.tornTail) badLine(s, pendingBadLine);
  return s;
}

void writeInfo(const fs::path& dir, nlohmann::json info, const std::string& state) {
  info["state"] = state;
  info["updated"] = utcNow();
  writeFileAtomic(dir / kInfoFile, jsonText(info, 2) + "\n");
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

void completeJournal(const fs::path& dir, JournalState& s, JournalWriter& journal, SessionResult& r,
                     const session::Log& log) {
  if (s.tornTail) {
    journal.endTornLine();
    journal.append({{"event", "journal-repaired"}, {"line", s.tornLine}});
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

}  // namespace skin::capture::detail
