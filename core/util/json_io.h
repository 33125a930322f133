#pragma once
// The one way skinstudio reads and writes JSON. Reading bounds the size and the nesting depth
// before nlohmann-json sees the text (its parser, copies and dump recurse once per level: a
// document nested 100 000 deep overflows the stack), and turns every nlohmann exception — a
// number too large for a double, a key of the wrong type, a missing key — into skin::Error
// naming the file and, through JSON_DIAGNOSTICS, the key ("scene.json: (/subject/size) type must
// be number, but is string"). Writing replaces invalid UTF-8 (a non-UTF-8 path) instead of
// throwing halfway through an output.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <type_traits>

#include "core/util/error.h"
#include "core/util/file_read.h"

namespace skin {

// Deeper than any document skinstudio writes (a rig profile, the deepest, nests 6 levels) and far
// from the depth at which recursion exhausts a thread's stack.
inline constexpr int kMaxJsonDepth = 64;

// The deepest nesting of arrays and objects in `text` (strings are skipped); stops counting at
// `limit` + 1.
int jsonNestingDepth(std::string_view text, int limit = kMaxJsonDepth);

// One JSON value: `text` must hold exactly one (whitespace around it is allowed). Errors name
// `source`.
nlohmann::json parseJson(std::string_view text, std::string_view source,
                         int maxDepth = kMaxJsonDepth);

// parseJson of a whole regular file no larger than `maxBytes`.
nlohmann::json readJsonFile(const std::filesystem::path& path,
                            std::size_t maxBytes = kMaxJsonFileBytes);

// nlohmann's message without its "[json.exception.type_error.302] " prefix.
std::string jsonErrorMessage(const nlohmann::json::exception& e);

// Runs `interpret` (code that reads values out of a parsed document) and rethrows any nlohmann
// exception as skin::Error "SOURCE: MESSAGE", so that a wrong type names the file and the key; a
// skin::Error that does not name `source` yet gets it as a prefix.
[[noreturn]] void rethrowNamingSource(std::string_view source);
template <class F>
decltype(auto) interpretJson(std::string_view source, F&& interpret) {
  try {
    return std::forward<F>(interpret)();
  } catch (...) {
    rethrowNamingSource(source);
  }
}

// The JSON text of `j` (compact with indent < 0); invalid UTF-8 becomes U+FFFD.
std::string jsonText(const nlohmann::json& j, int indent = -1);

// An integer in [lo, hi] from a JSON value: a JSON integer, or a number with no fractional part.
// nlohmann's get<int>() wraps 4294967298 to 2 and truncates 16.9; this refuses both, naming `key`.
std::int64_t jsonIntegerIn(const nlohmann::json& value, std::string_view key, std::int64_t lo,
                           std::int64_t hi);

template <class T>
T jsonInteger(const nlohmann::json& value, std::string_view key,
              T lo = std::numeric_limits<T>::min(), T hi = std::numeric_limits<T>::max()) {
  static_assert(std::is_integral_v<T> && sizeof(T) <= sizeof(std::int64_t));
  const auto clampedHi =
      static_cast<std::int64_t>(std::min<std::uint64_t>(static_cast<std::uint64_t>(hi), INT64_MAX));
  return static_cast<T>(jsonIntegerIn(value, key, static_cast<std::int64_t>(lo), clampedHi));
}

}  // namespace skin
