#pragma once
// The one error style of skinstudio: functions throw skin::Error with a one-line message that
// names the file, key or value at fault. Front ends (CLI, GUI) catch it and show the message.
#include <sstream>
#include <stdexcept>
#include <string>

namespace skin {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Concatenates streamable parts into one string: concat("line ", 3, ": bad value").
template <class... Parts>
std::string concat(const Parts&... parts) {
  std::ostringstream out;
  out.precision(10);
  (out << ... << parts);
  return out.str();
}

template <class... Parts>
[[noreturn]] void fail(const Parts&... parts) {
  throw Error(concat(parts...));
}

// Throws unless value is finite; `what` names the value in the message.
void requireFinite(double value, const char* what);

}  // namespace skin
