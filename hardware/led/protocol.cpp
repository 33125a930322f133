#include "hardware/led/protocol.h"

#include <charconv>
#include <cmath>

namespace skin::led {

std::string faultNames(unsigned flags) {
  static const std::pair<unsigned, const char*> names[] = {
      {kFaultOverTemperature, "over-temperature"},
      {kFaultBlueLimit, "blue-limit"},
      {kFaultWatchdog, "watchdog"},
      {kFaultSupply, "supply"}};
  std::string out;
  for (const auto& [bit, name] : names)
    if (flags & bit) out += (out.empty() ? "" : ",") + std::string(name);
  return out.empty() ? "none" : out;
}

std::vector<std::string_view> tokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && line[i] == ' ') ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

namespace {

bool printable(std::string_view line) {
  for (const char c : line)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) return false;
  return true;
}

// Request ids are 1..2^31-1; a reply may also carry 0, the id of a line the device could not
// parse.
std::uint32_t parseId(std::string_view text, std::uint32_t lowest) {
  std::uint32_t id = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), id);
  if (ec != std::errc() || end != text.data() + text.size() || id < lowest || id > 2147483647u)
    throw ProtocolError("syntax", concat("id '", text, "' is not an integer ", lowest, "..2^31-1"));
  return id;
}

}  // namespace

Request parseRequest(std::string_view line) {
  if (line.size() >= kMaxLineBytes)
    throw ProtocolError("overflow", concat("line longer than ", kMaxLineBytes - 1, " bytes"));
  if (!printable(line)) throw ProtocolError("syntax", "line contains non-printable bytes");
  const auto t = tokens(line);
  if (t.size() < 2) throw ProtocolError("syntax", "expected '<id> <COMMAND> [arguments]'");
  Request r;
  r.id = parseId(t[0], 1);
  r.command = std::string(t[1]);
  for (char& c : r.command)
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  for (std::size_t i = 2; i < t.size(); ++i) r.args.emplace_back(t[i]);
  return r;
}

Message parseMessage(std::string_view line) {
  if (!printable(line)) throw ProtocolError("syntax", "line contains non-printable bytes");
  const auto t = tokens(line);
  if (t.empty()) throw ProtocolError("syntax", "empty line");
  Message m;
  std::size_t next = 0;
  if (t[0] == "!") {
    if (t.size() < 2) throw ProtocolError("syntax", "event without a name");
    m.kind = Message::Kind::Event;
    m.name = std::string(t[1]);
    next = 2;
  } else {
    m.id = parseId(t[0], 0);
    if (t.size() < 2) throw ProtocolError("syntax", "reply without OK or ERR");
    if (t[1] == "OK") {
      m.kind = Message::Kind::Ok;
      next = 2;
    } else if (t[1] == "ERR") {
      if (t.size() < 3) throw ProtocolError("syntax", "ERR reply without a code");
      m.kind = Message::Kind::Error;
      m.name = std::string(t[2]);
      const std::size_t at = line.find(t[2]) + t[2].size();
      std::string_view rest = line.substr(at);
      while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
      m.text = std::string(rest);
      return m;
    } else {
      throw ProtocolError("syntax", concat("reply word '", t[1], "' is neither OK nor ERR"));
    }
  }
  for (std::size_t i = next; i < t.size(); ++i) {
    const std::size_t eq = t[i].find('=');
    if (eq == std::string_view::npos || eq == 0)
      m.words.emplace_back(t[i]);
    else
      m.fields[std::string(t[i].substr(0, eq))] = std::string(t[i].substr(eq + 1));
  }
  return m;
}

Fields parseFields(const std::vector<std::string>& args, std::size_t from) {
  Fields f;
  for (std::size_t i = from; i < args.size(); ++i) {
    const std::size_t eq = args[i].find('=');
    if (eq == std::string::npos || eq == 0)
      throw ProtocolError("syntax", concat("expected KEY=VALUE, got '", args[i], "'"));
    const std::string key = args[i].substr(0, eq);
    if (!f.emplace(key, args[i].substr(eq + 1)).second)
      throw ProtocolError("syntax", concat("'", key, "' given twice"));
  }
  return f;
}

int channelIndex(std::string_view name) {
  for (int c = 0; c < kChannelCount; ++c)
    if (name == kChannels[static_cast<std::size_t>(c)]) return c;
  return -1;
}

long parseInteger(std::string_view text, long lo, long hi, std::string_view what) {
  long v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || v < lo || v > hi)
    throw ProtocolError("bad-value",
                        concat(what, " '", text, "' is not an integer in ", lo, "..", hi));
  return v;
}

double parseDecimal(std::string_view text, double lo, double hi, std::string_view what) {
  // from_chars, not strtod: a Qt application runs under the user's locale (decimal commas).
  double v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v) || v < lo ||
      v > hi)
    throw ProtocolError("bad-value",
                        concat(what, " '", text, "' is not a number in ", lo, "..", hi));
  return v;
}

std::string fixedPoint(double value, int decimals) {
  char b[64];
  const auto r = std::to_chars(b, b + sizeof b, value, std::chars_format::fixed, decimals);
  if (r.ec != std::errc()) return concat(value);
  return std::string(b, r.ptr);
}

std::string formatRequest(std::uint32_t id, std::string_view commandAndArgs) {
  return concat(id, " ", commandAndArgs, "\n");
}

}  // namespace skin::led
