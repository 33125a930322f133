#include "core/util/parse.h"

#include <charconv>
#include <cmath>

#include "core/util/error.h"

namespace skin {

double parseNumber(std::string_view text, std::string_view what) {
  double v = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size())
    fail(what, ": '", text, "' is not a number");
  if (!std::isfinite(v)) fail(what, ": '", text, "' is not finite");
  return v;
}

std::vector<double> parseNumberList(std::string_view text, char separator, std::size_t count,
                                    std::string_view what) {
  std::vector<double> out;
  std::size_t pos = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t next = i + 1 < count ? text.find(separator, pos) : text.size();
    if (next == std::string_view::npos ||
        (i + 1 == count && text.find(separator, pos) != std::string_view::npos))
      fail(what, " '", text, "': expected ", count, " numbers separated by '", separator, "'");
    out.push_back(parseNumber(text.substr(pos, next - pos), concat(what, " '", text, "'")));
    pos = next + 1;
  }
  return out;
}

}  // namespace skin
