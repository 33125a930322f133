// CameraNames::load on any bytes (cameras.json: serial number → name).
#include "hardware/camera/camera_rig.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("cameras.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] {
    const auto names = skin::camera::CameraNames::load(path);
    (void)names.nameOf("EMU800D0001");
  });
  return 0;
}
