// The Antera height reader (an OBJ's vertex heights rasterised onto a small grid) on any bytes.
#include "core/fit/antera.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("height.obj", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::rasteriseObjHeight(path, 16, 12); });
  return 0;
}
