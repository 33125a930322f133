#pragma once
// Writes that never leave a half-written file: data goes to a temporary file next to the target,
// is flushed, and is renamed over it.
#include <filesystem>
#include <string_view>

namespace skin {

// Throws skin::Error naming the path on failure; the target is then untouched.
void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes);

}  // namespace skin
