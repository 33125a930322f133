#pragma once
// Shared by the libFuzzer targets (tests/fuzz/CMakeLists.txt): a per-process scratch folder for
// readers that take a path, and the one rule of every harness — skin::Error is the expected
// rejection of a bad input, anything else escaping (another exception type, a crash, a sanitizer
// report) is a finding.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <system_error>

#include "core/util/error.h"

namespace skin::fuzz {

inline std::string_view asText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// A folder of this process's own (removed at exit), so that parallel fuzzers and the CTest
// replays never share files.
class ScratchDir {
 public:
  ScratchDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("skin-fuzz-" + std::to_string(static_cast<long>(::getpid())));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline const std::filesystem::path& scratch() {
  static const ScratchDir dir;
  return dir.path();
}

// Writes bytes to `name` in the scratch folder (replacing it) and returns its path.
inline std::filesystem::path writeScratch(const std::string& name, std::string_view bytes) {
  const std::filesystem::path p = scratch() / name;
  std::filesystem::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) std::abort();  // the harness itself failed, not the code under test
  return p;
}

// Runs `f`; a skin::Error is the reader refusing the input, which is fine.
template <class F>
void expectRejectionOnly(F&& f) {
  try {
    f();
  } catch (const skin::Error&) {
  }
}

}  // namespace skin::fuzz
