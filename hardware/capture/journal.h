#pragma once
// A capture session's journal (docs/formats.md "Capture session"): journal.jsonl, one JSON
// object per line, appended and synced record by record. The writer holds an exclusive flock
// that a crashed writer's death releases; the readers below are the one place a journal's text
// is parsed — the session workflow folds it into the session's state, the Capture workspace
// watches a capture's progress through readProgress.
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace skin::capture {

inline constexpr const char* kJournalFile = "journal.jsonl";

// One line of a journal, numbered from 1; `record` is null when the line is not a JSON object
// (a torn write, or damage).
struct JournalLine {
  int number = 0;
  nlohmann::json record;
};
struct JournalText {
  std::vector<JournalLine> lines;  // empty lines are skipped
  bool tornTail = false;           // the text does not end with a newline
};
JournalText parseJournal(const std::string& text);

// The journal's records in order, the lines that are not records left out: for watching a
// capture that is writing it. A journal not there (yet) reads as empty; never throws.
std::vector<nlohmann::json> readJournal(const std::filesystem::path& sessionDir);

// What a capture has journaled so far, per camera (by name).
struct CameraProgress {
  int files = 0;
  std::string warning;  // the last camera-failed error or exposure problem; empty: none
};
struct CaptureProgress {
  bool started = false;    // session.json is readable
  int filesPerCamera = 0;  // the session's total per camera: steps × files per step
  std::map<std::string, CameraProgress> cameras;
  std::vector<std::string> files;  // journaled files, relative to the session, in journal order
};
// Never throws: a session not created yet reads as not started.
CaptureProgress readProgress(const std::filesystem::path& sessionDir);

// The current time as the journal writes it (ISO 8601, UTC, milliseconds).
std::string utcNow();

// The append-only writer: each record gets its time ("t") and is synced before append returns.
// Throws skin::Error when another process holds the journal.
class JournalWriter {
 public:
  JournalWriter(const std::filesystem::path& path, bool create);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;

  void append(nlohmann::json event);
  // A torn last line (a crash mid-write) is ended so that the next record starts a line.
  void endTornLine() { writeAll("\n"); }

 private:
  void writeAll(const std::string& line);
  std::filesystem::path path_;
  int fd_ = -1;
  std::mutex mutex_;
};

// Whether another process holds the session's journal lock.
bool journalLocked(const std::filesystem::path& journal);

}  // namespace skin::capture
