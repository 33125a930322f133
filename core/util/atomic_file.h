#pragma once
// Writes that never leave a half-written file: data goes to a temporary file next to the target,
// is flushed, and is renamed over it.
#include <filesystem>
#include <functional>
#include <string_view>

namespace skin {

// A unique hidden name next to `path` that keeps its extension (writers that pick the format by
// extension need it): "dir/.name.tmp<pid>-<random>.ext". Throws if the folder does not exist.
std::filesystem::path temporarySiblingPath(const std::filesystem::path& path);

// Throws skin::Error naming the path on failure; the target is then untouched.
void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// A new folder that appears whole or not at all: `fill` writes into a temporary sibling, which
// is then renamed to `dir`; if `fill` throws, the sibling is removed. An existing `dir` is an
// error (what `what` names is never written over).
void createFolderAtomic(const std::filesystem::path& dir, std::string_view what,
                        const std::function<void(const std::filesystem::path& temporary)>& fill);

}  // namespace skin
