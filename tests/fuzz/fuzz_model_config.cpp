// SkinModelConfig::load on any bytes, and the hash of a configuration that loads.
#include "core/skin/model_config.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("config.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::SkinModelConfig::load(path).hash(); });
  return 0;
}
