// RigProfile::load on any bytes, and the hash of a profile that loads (dump of its provenance).
#include "core/rig/rig_profile.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("rig.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::RigProfile::load(path).hash(); });
  return 0;
}
