#pragma once
// LED sphere controller protocol v1 (docs/led-protocol.md): ASCII lines, a request id echoed by
// the reply, unsolicited events prefixed with "!". Plain C++ (no Qt), shared by the host-side
// controller, the firmware emulator and the fuzz target.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/util/error.h"

namespace skin::led {

inline constexpr int kProtocolVersion = 1;
inline constexpr std::size_t kMaxLineBytes = 256;  // including the terminating LF
inline constexpr int kChannelCount = 6;
// The sphere's LED types, in the rig profile's order and spelling.
inline constexpr std::array<const char*, kChannelCount> kChannels = {"W27", "W40",   "W57",
                                                                     "Red", "Green", "Blue"};
inline constexpr int kBlueChannel = 5;
inline constexpr int kMaxPreset = 15;  // presets 1..15; 0 is the fixed all-off preset
inline constexpr int kCameraOutputs = 9;
inline constexpr std::uint32_t kMaxLevel = 65535;  // 16-bit PWM duty

// Fault flags reported by STATUS (bit values).
enum Fault : unsigned {
  kFaultOverTemperature = 1u << 0,
  kFaultBlueLimit = 1u << 1,
  kFaultWatchdog = 1u << 2,
  kFaultSupply = 1u << 3,
};
std::string faultNames(unsigned flags);  // "over-temperature,blue-limit" or "none"

// An error the device reports as `<id> ERR <code> <message>`.
class ProtocolError : public Error {
 public:
  ProtocolError(std::string code, const std::string& message)
      : Error(message), code_(std::move(code)) {}
  const std::string& code() const { return code_; }

 private:
  std::string code_;
};

// key=value fields in the order given; a key appears at most once.
using Fields = std::map<std::string, std::string>;

struct Request {
  std::uint32_t id = 0;
  std::string command;            // upper case, e.g. "PRESET"
  std::vector<std::string> args;  // the remaining tokens
};

// What the host reads: a reply to request `id`, or an event.
struct Message {
  enum class Kind { Ok, Error, Event } kind = Kind::Ok;
  std::uint32_t id = 0;            // 0 for events
  std::string name;                // the event name, or the error code
  std::vector<std::string> words;  // tokens that are not key=value (e.g. "LEDSPHERE")
  Fields fields;
  std::string text;  // an error's message
};

// Splits on runs of spaces; a CR before the LF is tolerated by the callers.
std::vector<std::string_view> tokens(std::string_view line);

// Device side. Throws ProtocolError("syntax", ...) for a line without an id or command.
Request parseRequest(std::string_view line);
// Host side. Throws ProtocolError("syntax", ...) for a line that is neither a reply nor an event.
Message parseMessage(std::string_view line);

// "W27=100 Blue=7" → fields; throws ProtocolError("syntax") on a token without '=' or a repeat.
Fields parseFields(const std::vector<std::string>& args, std::size_t from = 0);
// The channel index of a name (case-sensitive, as in kChannels), or -1.
int channelIndex(std::string_view name);
// Decimal integer in [lo, hi]; throws ProtocolError("bad-value") naming `what`.
long parseInteger(std::string_view text, long lo, long hi, std::string_view what);
// Finite decimal number in [lo, hi]; throws ProtocolError("bad-value") naming `what`.
double parseDecimal(std::string_view text, double lo, double hi, std::string_view what);

// A decimal with `decimals` places, independent of the C locale (a Qt application runs under the
// user's, whose decimal separator may be a comma).
std::string fixedPoint(double value, int decimals);

std::string formatRequest(std::uint32_t id, std::string_view commandAndArgs);

}  // namespace skin::led
