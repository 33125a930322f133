#pragma once
// The on-disk cache of scattering profiles (docs/formats.md "Profile cache"), beside the LUT
// cache: light-independent spectral profiles and per-light tables, each file named by the
// digest of everything its values depend on, so that a render after a restart pays nothing.
// A file is versioned, records that key and its arrays' sizes, and carries the SHA-256 of its
// header and payload; anything else is refused with an error naming the file.
#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace skin {

inline constexpr int kProfileCacheVersion = 1;

// $XDG_CACHE_HOME/skinstudio/profiles (or ~/.cache/skinstudio/profiles).
std::filesystem::path profileCacheDirectory();

// Writes `arrays` (doubles) under `kind` ("spectral" or "table") and `key` atomically.
void writeProfileCache(const std::filesystem::path& path, const std::string& kind,
                       const std::string& key, const std::vector<std::span<const double>>& arrays);

// The arrays of a cache file whose kind and key match and whose array sizes are exactly
// `counts` (the reader never allocates more than those). Throws skin::Error naming the file and
// what is wrong: missing, bad magic, another version, truncated, another key, sizes, checksum.
std::vector<std::vector<double>> readProfileCache(const std::filesystem::path& path,
                                                  const std::string& kind, const std::string& key,
                                                  const std::vector<std::size_t>& counts);

}  // namespace skin
