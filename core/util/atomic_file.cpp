#include "core/util/atomic_file.h"

#include <unistd.h>
#include <cstdio>
#include <fstream>
#include <random>

#include "core/util/error.h"

namespace skin {

std::filesystem::path temporarySiblingPath(const std::filesystem::path& path) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    fail(path.string(), ": folder ", dir.string(), " does not exist");
  std::random_device rd;
  std::string name = ".";
  name.append(path.stem().string()).append(".tmp").append(std::to_string(::getpid()));
  name.append("-").append(std::to_string(rd())).append(path.extension().string());
  return dir / name;
}

void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const std::filesystem::path tmp = temporarySiblingPath(path);
  std::error_code ec;
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail(path.string(), ": cannot create a temporary file in ", dir.string());
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      std::filesystem::remove(tmp, ec);
      fail(path.string(), ": write failed (disk full?)");
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    fail(path.string(), ": cannot replace the file (", ec.message(), ")");
  }
}

void createFolderAtomic(const std::filesystem::path& dir, std::string_view what,
                        const std::function<void(const std::filesystem::path& temporary)>& fill) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(dir, ec)) fail(dir.string(), ": already exists; ", what, " go to a new folder");
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec)) fail(parent.string(), ": no such folder");
  const fs::path temporary = temporarySiblingPath(dir);
  if (!fs::create_directory(temporary, ec))
    fail(temporary.string(), ": cannot create (", ec.message(), ")");
  try {
    fill(temporary);
    fs::rename(temporary, dir, ec);
    if (ec) fail(dir.string(), ": cannot move the finished folder into place (", ec.message(), ")");
  } catch (...) {
    fs::remove_all(temporary, ec);
    throw;
  }
}

}  // namespace skin
