#include "core/util/json_io.h"

#include <cmath>

namespace skin {

int jsonNestingDepth(std::string_view text, int limit) {
  int depth = 0, deepest = 0;
  bool inString = false, escaped = false;
  for (char c : text) {
    if (inString) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        inString = false;
      continue;
    }
    if (c == '"') {
      inString = true;
    } else if (c == '[' || c == '{') {
      if (++depth > deepest) deepest = depth;
      if (deepest > limit) return deepest;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

std::string jsonErrorMessage(const nlohmann::json::exception& e) {
  std::string_view what = e.what();
  if (what.starts_with("[json.exception.")) {
    if (const auto end = what.find("] "); end != std::string_view::npos)
      what.remove_prefix(end + 2);
  }
  return std::string(what);
}

void rethrowNamingSource(std::string_view source) {
  try {
    throw;
  } catch (const nlohmann::json::exception& e) {
    fail(source, ": ", jsonErrorMessage(e));
  } catch (const Error& e) {
    if (std::string_view(e.what()).starts_with(source)) throw;
    fail(source, ": ", e.what());
  }
}

nlohmann::json parseJson(std::string_view text, std::string_view source, int maxDepth) {
  if (jsonNestingDepth(text, maxDepth) > maxDepth)
    fail(source, ": JSON nested more than ", maxDepth, " levels deep");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(source, ": not valid JSON (", jsonErrorMessage(e), ")");
  }
}

nlohmann::json readJsonFile(const std::filesystem::path& path, std::size_t maxBytes) {
  return parseJson(readTextFile(path, maxBytes), path.string());
}

std::string jsonText(const nlohmann::json& j, int indent) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::int64_t jsonIntegerIn(const nlohmann::json& value, std::string_view key, std::int64_t lo,
                           std::int64_t hi) {
  std::int64_t v = 0;
  if (value.is_number_unsigned()) {
    const auto u = value.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) fail(key, " = ", u, " is more than ", hi);
    v = static_cast<std::int64_t>(u);
  } else if (value.is_number_integer()) {
    v = value.get<std::int64_t>();
  } else if (value.is_number_float()) {
    const double d = value.get<double>();
    if (!std::isfinite(d) || d != std::floor(d)) fail(key, " = ", d, " is not a whole number");
    if (d < static_cast<double>(lo) || d > static_cast<double>(hi))
      fail(key, " = ", d, " is outside [", lo, ", ", hi, "]");
    v = static_cast<std::int64_t>(d);
  } else {
    fail(key, ": expected a whole number, got ", value.type_name());
  }
  if (v < lo || v > hi) fail(key, " = ", v, " is outside [", lo, ", ", hi, "]");
  return v;
}

}  // namespace skin
