// Scene::load on any bytes. Relative names in it (a rig file, maps:) resolve inside the scratch
// folder, where there is nothing but the scene itself.
#include "core/sim/scene.h"
#include "core/util/json_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("scene.json", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::jsonText(skin::Scene::load(path).toJson()); });
  return 0;
}
