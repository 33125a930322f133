// CapturePreset::load of a file on any bytes (a file that exists is never taken for a built-in
// preset's name).
#include "hardware/capture/capture_preset.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("preset.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly(
      [&] { (void)skin::capture::CapturePreset::load(path.string()).toJson(); });
  return 0;
}
