#pragma once
// The one way skinstudio reads a whole input file: regular files only (a FIFO would block, a
// device such as /dev/zero never ends) and never more than the format allows.
#include <cstddef>
#include <filesystem>
#include <string>

namespace skin {

// Size caps per kind of file. A cap is far above any real file of its kind and far below what
// would exhaust memory; the error names the cap so that a user with a larger file knows why.
inline constexpr std::size_t kMiB = std::size_t(1) << 20;
inline constexpr std::size_t kMaxJsonFileBytes = 64 * kMiB;      // configurations, manifests
inline constexpr std::size_t kMaxTableFileBytes = 256 * kMiB;    // CSV / CGATS / OBJ text
inline constexpr std::size_t kMaxBinaryFileBytes = 8192 * kMiB;  // LUTs, search trees, networks

// The whole file. Throws skin::Error naming the file when it does not exist, is not a regular
// file (folder, FIFO, device, socket), is larger than `maxBytes`, or cannot be read.
std::string readTextFile(const std::filesystem::path& path,
                         std::size_t maxBytes = kMaxTableFileBytes);

}  // namespace skin
