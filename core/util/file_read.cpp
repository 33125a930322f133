#include "core/util/file_read.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

namespace {

const char* fileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

struct Descriptor {
  int fd;
  ~Descriptor() { ::close(fd); }
};

}  // namespace

std::string readTextFile(const std::filesystem::path& path, std::size_t maxBytes) {
  const std::string file = path.string();
  // O_NONBLOCK: opening a FIFO for reading must not wait for a writer; fstat then refuses it.
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) fail(file, ": no such file");
    fail(file, ": cannot open for reading (", std::strerror(errno), ")");
  }
  const Descriptor guard{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) fail(file, ": cannot read (", std::strerror(errno), ")");
  if (!S_ISREG(st.st_mode)) fail(file, ": is ", fileKind(st.st_mode), ", not a file");
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size > maxBytes)
    fail(file, ": is ", size, " bytes, more than the ", maxBytes,
         " bytes this kind of file may have");
  // A LUT or search tree is tens of MB: on huge pages before its first touch (memory.h).
  std::string bytes;
  bytes.reserve(size);
  adviseHugePages(bytes.data(), size);
  bytes.resize(size);
  std::size_t have = 0;
  while (have < size) {
    const ssize_t n = ::read(fd, bytes.data() + have, size - have);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(file, ": read error (", std::strerror(errno), ")");
    if (n == 0) fail(file, ": shrank while being read (", have, " of ", size, " bytes)");
    have += static_cast<std::size_t>(n);
  }
  char extra;
  if (::read(fd, &extra, 1) > 0) fail(file, ": grew while being read");
  return bytes;
}

}  // namespace skin
