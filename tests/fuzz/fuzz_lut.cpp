// Lut::load on any bytes: the header JSON, the axes and the payload size and hash.
#include "core/lut/lut.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("input.lut", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] {
    const skin::Lut lut = skin::Lut::load(path);
    (void)lut.info();  // what `lut info` prints of a file that loaded
  });
  return 0;
}
