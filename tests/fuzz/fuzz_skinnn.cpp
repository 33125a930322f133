// NnCascade::load on any bytes (a .skinnn network model), and its JSON of a model that loads.
#include "core/nn/cascade.h"
#include "core/util/json_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("model.skinnn", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly(
      [&] { (void)skin::jsonText(skin::NnCascade::load(path).toJson()); });
  return 0;
}
