// readProfileCache on any bytes: the magic, version, header size and JSON, the key, the array
// sizes, the payload length and its checksum (a table of 4 + 2 values under key "fuzz").
#include "core/render/profile_store.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("input.skinprof", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] {
    const auto arrays = skin::readProfileCache(path, "table", "fuzz", {4, 2});
    if (arrays.size() != 2 || arrays[0].size() != 4 || arrays[1].size() != 2) std::abort();
  });
  return 0;
}
