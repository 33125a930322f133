// runningEmulators on any bytes: the announcement a running `camera emulate` leaves in
// $XDG_RUNTIME_DIR/skinstudio/camera-emulators.json (set to the scratch folder here).
#include <cstdlib>

#include "hardware/capture/rig_connection.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ::setenv("XDG_RUNTIME_DIR", skin::fuzz::scratch().c_str(), 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  skin::fuzz::writeScratch("skinstudio/camera-emulators.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([] { (void)skin::capture::runningEmulators(); });
  return 0;
}
