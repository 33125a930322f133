#include <algorithm>

#include "core/util/error.h"
#include "core/util/sha256.h"
#include "hardware/capture/capture_session.h"
#include "hardware/capture/session_state.h"

// Reading sessions: verification, the state, the interrupted sessions of a folder, the pairs of
// views to fit. Nothing here writes.
namespace skin::capture::session {

namespace fs = std::filesystem;
using namespace detail;

VerifyReport verify(const fs::path& dir, const JobContext& ctx) {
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

std::vector<fs::path> interrupted(const fs::path& parent) {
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

std::string stateOf(const fs::path& dir) {
  const JournalState s = readState(dir);
  if (s.closed) return s.closedState;
  return journalLocked(dir / kJournalFile) ? "in-use" : "interrupted";
}

nlohmann::json readInfo(const fs::path& dir) {
  return readState(dir).info;
}

RigProfile rigProfileOf(const fs::path& dir) {
  const nlohmann::json info = readInfo(dir);
  return RigProfile::fromJson(info.at("rig_profile").at("profile"),
                              (dir / kInfoFile).string() + " rig profile");
}

std::vector<ViewPair> viewPairs(const fs::path& dir) {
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

}  // namespace skin::capture::session
