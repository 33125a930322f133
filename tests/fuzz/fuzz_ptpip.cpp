// The PTP/IP packets a host sends, as skinstudio's camera emulator parses and answers them: any
// bytes, read as a stream of packets on the command connection (ptpip::parseHeader,
// ptpip::readCommand), each command handled by a fresh EmulatedCamera. The first byte picks a
// generic PTP camera or a Canon EOS one. (The host side of PTP/IP in skinstudio is libgphoto2's.)
#include <string>

#include "hardware/camera/ptp.h"
#include "hardware/camera/ptpip_server.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

namespace camera = skin::camera;

// Packets off the input, as readPacket takes them off the socket; the end of the input is the
// host closing the connection.
struct Stream {
  std::string_view rest;
  camera::ptpip::Packet next() {
    if (rest.size() < 8) skin::fail("end of input");
    const auto [length, type] = camera::ptpip::parseHeader(rest.substr(0, 8));
    if (!length || *length > rest.size() - 8) skin::fail("end of input");
    camera::ptpip::Packet p{type, std::string(rest.substr(8, *length))};
    rest.remove_prefix(8 + *length);
    return p;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  camera::EmulatedCameraSpec spec;
  spec.canon = data[0] & 1;
  camera::EmulatedCamera cam(
      spec, [](const camera::ShotRequest& r) { return std::string(r.raw ? "II*-raw" : "jpeg"); },
      {});
  Stream in{skin::fuzz::asText(data + 1, size - 1)};
  skin::fuzz::expectRejectionOnly([&] {
    for (int commands = 0; commands < 64 && !in.rest.empty(); ++commands) {
      const camera::ptpip::Packet request = in.next();
      if (request.type != skin::camera::ptp::CommandRequest) continue;
      const auto op = camera::ptpip::readCommand(request.body, [&] { return in.next(); });
      (void)cam.handle(op);
      cam.waitForRenders(5);  // a capture's file is there before the next command: deterministic
      (void)cam.takeEvents();
    }
  });
  return 0;
}
