// The fault specs of both emulators on the same bytes: the LED controller's (--faults of
// `led emulate`) and a camera's (`camera emulate --faults`).
#include "hardware/camera/emulated_camera.h"
#include "hardware/led/pty_emulator.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = skin::fuzz::asText(data, size);
  skin::fuzz::expectRejectionOnly([&] { (void)skin::led::FaultSpec::parse(text); });
  skin::fuzz::expectRejectionOnly([&] { (void)skin::camera::CameraFaults::parse(text); });
  return 0;
}
