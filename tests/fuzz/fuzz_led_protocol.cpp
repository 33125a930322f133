// libFuzzer target for the LED controller protocol (tests/fuzz/CMakeLists.txt): any
// bytes, split into lines, go to the firmware's line handler and the host's reply parser. Beyond
// "no crash, no sanitizer report", the firmware must answer every line with exactly one reply,
// echoing the request id (or 0 for a line it cannot parse), everything else it sends must be an
// event, and every line must be one the host parses.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "hardware/led/firmware.h"
#include "hardware/led/protocol.h"

namespace {

void require(bool ok) {
  if (!ok) std::abort();
}

void checkOutput(const std::string& line) {
  require(line.size() < 4 * skin::led::kMaxLineBytes);
  try {
    skin::led::parseMessage(line);
  } catch (const skin::Error&) {
    std::abort();  // the firmware sent something its own host cannot read
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  skin::led::LedFirmware firmware;
  skin::led::Micros now = 0;
  std::size_t start = 0;
  while (start < input.size()) {
    const std::size_t lf = std::min(input.find('\n', start), input.size());
    const std::string_view line = input.substr(start, lf - start);
    start = lf + 1;
    now += 7919;  // the clock moves on between lines, so timed events fire too
    try {
      skin::led::parseMessage(line);  // the host's parser on arbitrary bytes
    } catch (const skin::Error&) {
    }
    const skin::led::LedFirmware::Response response = firmware.handle(line, now);
    const skin::led::Message reply = skin::led::parseMessage(response.reply);
    require(reply.kind != skin::led::Message::Kind::Event);
    try {
      require(reply.id == 0 || reply.id == skin::led::parseRequest(line).id);
    } catch (const skin::Error&) {
      require(reply.id == 0);
    }
    for (const auto& l : response.lines()) checkOutput(l);
    for (const auto& l : response.due)
      require(skin::led::parseMessage(l).kind == skin::led::Message::Kind::Event);
    for (const auto& l : response.caused)
      require(skin::led::parseMessage(l).kind == skin::led::Message::Kind::Event);
    for (const auto& l : firmware.advance(now + 500000)) checkOutput(l);
  }
  return 0;
}
