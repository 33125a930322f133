#pragma once
// Writes that never leave a half-written file: data goes to a temporary file next to the target,
// is flushed, and is renamed over it.
#include <filesystem>
#include <string_view>

namespace skin {

// A unique hidden name next to `path` that keeps its extension (writers that pick the format by
// extension need it): "dir/.name.tmp<pid>-<random>.ext". Throws if the folder does not exist.
std::filesystem::path temporarySiblingPath(const std::filesystem::path& path);

// Throws skin::Error naming the path on failure; the target is then untouched.
void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes);

}  // namespace skin
