#include "core/util/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <random>
#include <set>

#include "core/util/error.h"

namespace skin {

namespace fs = std::filesystem;

namespace {

// Temporaries older than this are not being written by a run that started after this process.
const fs::file_time_type kProcessStart = fs::file_time_type::clock::now();

fs::path folderOf(const fs::path& path) {
  return path.has_parent_path() ? path.parent_path() : fs::path(".");
}

void syncPath(const fs::path& path, int flags) {
  if (const int fd = ::open(path.c_str(), flags | O_CLOEXEC); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

// ".<stem>.tmp<pid>-<digits><ext>" → pid, or 0 when `name` is not of that pattern.
long temporaryOwner(const std::string& name, const std::string& prefix, const std::string& ext) {
  if (!name.starts_with(prefix) || !name.ends_with(ext) ||
      name.size() <= prefix.size() + ext.size())
    return 0;
  const std::string middle = name.substr(prefix.size(), name.size() - prefix.size() - ext.size());
  const auto dash = middle.find('-');
  if (dash == 0 || dash == std::string::npos || dash + 1 == middle.size()) return 0;
  for (std::size_t i = 0; i < middle.size(); ++i)
    if (i != dash && (middle[i] < '0' || middle[i] > '9')) return 0;
  return std::strtol(middle.substr(0, dash).c_str(), nullptr, 10);
}

void removeStaleTemporaries(const fs::path& dir, const std::string& prefix,
                            const std::string& ext) {
  // Once per folder and pattern: a capture writes hundreds of files into one camera folder, and
  // what a dead run left is there from the start.
  static std::mutex mutex;
  static std::set<std::string> cleaned;
  {
    const std::lock_guard lock(mutex);
    if (!cleaned.insert(dir.string() + '\0' + prefix + '\0' + ext).second) return;
  }
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const long pid = temporaryOwner(it->path().filename().string(), prefix, ext);
    if (pid <= 0 || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running
    std::error_code timeEc;
    if (fs::last_write_time(it->path(), timeEc) >= kProcessStart || timeEc) continue;
    std::error_code removeEc;
    fs::remove_all(it->path(), removeEc);
  }
}

}  // namespace

void requireWritableTarget(const fs::path& path) {
  if (path.empty()) fail("the output path is empty");
  const std::string file = path.string();
  std::error_code ec;
  if (!fs::is_directory(folderOf(path), ec))
    fail(file, ": folder ", folderOf(path).string(), " does not exist");
  const fs::file_status status = fs::symlink_status(path, ec);
  if (ec || status.type() == fs::file_type::not_found) return;
  switch (status.type()) {
    case fs::file_type::regular:
      return;
    case fs::file_type::symlink:
      fail(file, ": is a symbolic link; give the real file's path");
    case fs::file_type::directory:
      fail(file, ": is a folder, not a file");
    default:
      fail(file, ": exists and is not a regular file (a device, FIFO or socket)");
  }
}

fs::path temporarySiblingPath(const fs::path& path) {
  const fs::path dir = folderOf(path);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) fail(path.string(), ": folder ", dir.string(), " does not exist");
  const std::string prefix = "." + path.stem().string() + ".tmp";
  const std::string ext = path.extension().string();
  removeStaleTemporaries(dir, prefix, ext);
  std::random_device rd;
  return dir / (prefix + std::to_string(::getpid()) + "-" + std::to_string(rd()) + ext);
}

void commitTemporaryFile(const fs::path& temporary, const fs::path& path) {
  std::error_code ec;
  try {
    requireWritableTarget(path);
    syncPath(temporary, O_RDONLY);
    if (::rename(temporary.c_str(), path.c_str()) != 0)
      fail(path.string(), ": cannot replace the file (", std::strerror(errno), ")");
  } catch (...) {
    fs::remove(temporary, ec);
    throw;
  }
  syncPath(folderOf(path), O_RDONLY | O_DIRECTORY);
}

void writeFileAtomic(const fs::path& path, std::string_view bytes) {
  requireWritableTarget(path);
  const fs::path tmp = temporarySiblingPath(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0)
    fail(path.string(), ": cannot create a temporary file in ", folderOf(path).string(), " (",
         std::strerror(errno), ")");
  std::size_t done = 0;
  int writeErrno = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      writeErrno = n < 0 ? errno : ENOSPC;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  if (writeErrno == 0 && ::fsync(fd) != 0) writeErrno = errno;
  if (::close(fd) != 0 && writeErrno == 0) writeErrno = errno;
  if (writeErrno != 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    fail(path.string(), ": write failed (", std::strerror(writeErrno), ")");
  }
  commitTemporaryFile(tmp, path);
}

void createFolderAtomic(const fs::path& dir, std::string_view what,
                        const std::function<void(const fs::path& temporary)>& fill) {
  std::error_code ec;
  if (dir.empty()) fail("the output folder path is empty");
  if (fs::exists(fs::symlink_status(dir, ec)))
    fail(dir.string(), ": already exists; ", what, " go to a new folder");
  const fs::path parent = folderOf(dir);
  if (!fs::is_directory(parent, ec)) fail(parent.string(), ": no such folder");
  const fs::path temporary = temporarySiblingPath(dir);
  if (!fs::create_directory(temporary, ec))
    fail(temporary.string(), ": cannot create (", ec.message(), ")");
  try {
    fill(temporary);
    // RENAME_NOREPLACE: a plain rename would silently replace an empty folder created at `dir`
    // since the check above.
    if (::renameat2(AT_FDCWD, temporary.c_str(), AT_FDCWD, dir.c_str(), RENAME_NOREPLACE) != 0) {
      const int why = errno;
      if (why == EEXIST || why == ENOTEMPTY)
        fail(dir.string(), ": appeared while it was being written; ", what, " go to a new folder");
      fail(dir.string(), ": cannot move the finished folder into place (", std::strerror(why), ")");
    }
  } catch (...) {
    fs::remove_all(temporary, ec);
    throw;
  }
  syncPath(parent, O_RDONLY | O_DIRECTORY);
}

void requireNotAnInput(const fs::path& output, std::initializer_list<fs::path> inputs,
                       std::string_view what) {
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(fs::absolute(output, ec), ec);
  for (const fs::path& in : inputs) {
    if (in.empty()) continue;
    std::error_code e1, e2;
    const bool same =
        fs::equivalent(output, in, e1) || fs::weakly_canonical(fs::absolute(in, e2), e2) == out;
    if (same)
      fail(output.string(), ": the ", what, " is an input of this command (", in.string(),
           "); write it to another file");
  }
}

}  // namespace skin
