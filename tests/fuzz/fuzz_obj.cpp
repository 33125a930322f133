// loadObj on any bytes: vertices, texture coordinates, normals and faces of a Wavefront OBJ.
#include "core/render/mesh.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("mesh.obj", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::loadObj(path); });
  return 0;
}
