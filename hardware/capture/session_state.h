#pragma once
// A session's state as its files say (internal to hardware/capture): session.json and the
// journal folded into files by path, shots by step and the close record, and the repair of what
// a crash left. The session workflow (capture_session.h) is built on it.
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hardware/capture/capture_preset.h"
#include "hardware/capture/capture_session.h"
#include "hardware/capture/journal.h"

namespace skin::capture::detail {

inline constexpr const char* kSessionFormat = "skinstudio-capture-session";
inline constexpr const char* kInfoFile = "session.json";

struct SessionCamera {
  std::string name, serial;
};

struct JournalState {
  nlohmann::json info;  // session.json
  CapturePreset preset;
  std::vector<SessionCamera> cameras;
  std::vector<nlohmann::json> events;           // the applied records, in order
  std::map<std::string, nlohmann::json> files;  // relative path → its file record
  std::map<int, int> latestShot;                // step → the latest shot begun for it
  int lastShot = 0;
  bool closed = false;
  std::string closedState;
  bool tornTail = false;  // the last line is incomplete (not yet repaired)
  int tornLine = 0;       // its number, when tornTail
  std::vector<Problem> problems;

  int cameraIndexBySerial(const std::string& serial) const;
  int filesOf(int step, int shot, const std::string& serial) const;  // per camera
  bool stepComplete(int step) const;
  int firstIncompleteStep() const;  // -1: all complete
};

// Reads session.json (checked) and the journal; damaged lines become problems.
JournalState readState(const std::filesystem::path& dir);
void writeInfo(const std::filesystem::path& dir, nlohmann::json info, const std::string& state);

std::string lowerExtension(const std::string& name);
// <camera>/<camera>_<light>_<shot, 4 digits><ext>
std::string shotFileName(const std::string& camera, const std::string& light, int shot,
                         const std::string& ext);
bool isTemporaryName(const std::string& name);

// Finds what a crash left: a torn last line (ended and recorded), partial downloads (removed)
// and files renamed into place but not journaled (hashed and journaled as recovered).
void completeJournal(const std::filesystem::path& dir, JournalState& s, JournalWriter& journal,
                     SessionResult& r, const session::Log& log);

}  // namespace skin::capture::detail
