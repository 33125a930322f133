#pragma once
// Writes that never leave a half-written file and never touch anything but their target: data
// goes to a temporary file next to the target, is flushed to the disk, and is renamed over it.
// A target that exists must be a regular file: a device, FIFO, socket, folder or symbolic link
// there is refused rather than replaced (as root, renaming over /dev/full would turn the device
// into a file; a link could lead out of the folder the user meant).
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <string_view>

namespace skin {

// Throws skin::Error naming `path` unless it is a possible output: not empty, its folder exists,
// and it is either absent or a regular file (not a link to one).
void requireWritableTarget(const std::filesystem::path& path);

// A unique hidden name next to `path` that keeps its extension (writers that pick the format by
// extension need it): "dir/.name.tmp<pid>-<random>.ext". Throws if the folder does not exist.
// Temporaries of the same pattern left by processes that no longer run (a killed run) and older
// than this process are removed first (at the first call per folder and pattern).
std::filesystem::path temporarySiblingPath(const std::filesystem::path& path);

// Moves a finished temporary file over `path`: the file is synced to the disk, renamed, and the
// folder synced, so that a power loss leaves either the old or the new file. On failure the
// temporary is removed and skin::Error names `path`.
void commitTemporaryFile(const std::filesystem::path& temporary, const std::filesystem::path& path);

// Throws skin::Error naming the path on failure; the target is then untouched.
void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// A new folder that appears whole or not at all: `fill` writes into a temporary sibling, which
// is then renamed to `dir` (never over anything that appeared there meanwhile); if `fill` throws,
// the sibling is removed. An existing `dir` is an error (what `what` names is never written over).
void createFolderAtomic(const std::filesystem::path& dir, std::string_view what,
                        const std::function<void(const std::filesystem::path& temporary)>& fill);

// Refuses an output that is one of the command's inputs (the same file by path or by inode):
// writing it would destroy the data it is computed from. `what` names the output option.
void requireNotAnInput(const std::filesystem::path& output,
                       std::initializer_list<std::filesystem::path> inputs,
                       std::string_view what = "output");

}  // namespace skin
