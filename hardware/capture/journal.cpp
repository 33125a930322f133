#include "hardware/capture/journal.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>

#include "core/util/error.h"
#include "core/util/file_read.h"
#include "core/util/json_io.h"
#include "hardware/capture/session_state.h"

namespace skin::capture {

namespace fs = std::filesystem;

JournalText parseJournal(const std::string& text) {
  JournalText out;
  out.tornTail = !text.empty() && text.back() != '\n';
  std::size_t start = 0;
  int number = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    ++number;
    if (line.empty()) continue;
    JournalLine l{number, nullptr};
    try {
      nlohmann::json e = parseJson(line, kJournalFile);
      if (e.is_object()) l.record = std::move(e);
    } catch (const Error&) {
      // not a record: left null for the caller to judge (a torn tail, or damage)
    }
    out.lines.push_back(std::move(l));
  }
  return out;
}

std::vector<nlohmann::json> readJournal(const fs::path& sessionDir) {
  std::vector<nlohmann::json> out;
  std::string text;
  try {
    text = readTextFile(sessionDir / kJournalFile, kMaxTableFileBytes);
  } catch (const Error&) {
    return out;  // not there yet, or not a file: nothing to show
  }
  for (auto& l : parseJournal(text).lines)
    if (!l.record.is_null()) out.push_back(std::move(l.record));
  return out;
}

CaptureProgress readProgress(const fs::path& sessionDir) {
  CaptureProgress p;
  std::vector<nlohmann::json> events;
  try {
    detail::JournalState s = detail::readState(sessionDir);
    p.started = true;
    p.filesPerCamera = static_cast<int>(s.preset.steps.size()) * s.preset.filesPerCamera;
    events = std::move(s.events);
  } catch (const Error&) {
    events = readJournal(sessionDir);  // session.json not written yet (or unreadable)
  }
  std::map<std::string, std::string> cameraOfPath;
  for (const auto& e : events) {
    const std::string event = e.value("event", "");
    if (event == "file") {
      const std::string camera = e.value("camera", ""), path = e.value("path", "");
      ++p.cameras[camera].files;
      cameraOfPath[path] = camera;
      p.files.push_back(path);
    } else if (event == "camera-failed") {
      p.cameras[e.value("camera", "")].warning = e.value("error", "");
    } else if (event == "exposure" && e.contains("problem") && e["problem"].is_string()) {
      p.cameras[cameraOfPath[e.value("path", "")]].warning = e["problem"].get<std::string>();
    }
  }
  return p;
}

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

JournalWriter::JournalWriter(const fs::path& path, bool create) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC | (create ? O_CREAT : 0), 0644);
  if (fd_ < 0) fail(path.string(), ": ", std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fail(path.parent_path().string(),
         ": the session is in use by another skinstudio (its journal is locked)");
  }
}

JournalWriter::~JournalWriter() {
  ::close(fd_);
}

void JournalWriter::append(nlohmann::json event) {
  std::lock_guard lock(mutex_);
  event["t"] = utcNow();
  writeAll(jsonText(event) + "\n");
}

void JournalWriter::writeAll(const std::string& line) {
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail(path_.string(), ": journal write failed: ", std::strerror(errno));
    done += static_cast<std::size_t>(n);
  }
  if (::fdatasync(fd_) != 0) fail(path_.string(), ": journal sync failed: ", std::strerror(errno));
}

bool journalLocked(const fs::path& journal) {
  const int fd = ::open(journal.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = ::flock(fd, LOCK_SH | LOCK_NB) != 0;
  ::close(fd);
  return locked;
}

}  // namespace skin::capture
