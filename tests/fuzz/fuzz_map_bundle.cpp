// A map bundle's skinstudio:metadata on any bytes: a 2 × 1 EXR with the standard channels and
// the input as that header attribute, read back by readMapBundle. (The EXR decoding itself is
// OpenImageIO's.)

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "tests/fuzz/fuzz_image_threads.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  skin::Image img;
  img.width = 2;
  img.height = 1;
  img.channelNames = skin::standardMapChannels();
  img.channels = static_cast<int>(img.channelNames.size());
  img.pixels.assign(img.pixelCount() * img.channelNames.size(), 0.25f);
  img.attributes["skinstudio:metadata"] = std::string(skin::fuzz::asText(data, size));
  const auto path = skin::fuzz::scratch() / "maps.exr";
  try {
    skin::writeImage(path, img, skin::PixelFormat::Float32);
  } catch (const skin::Error&) {
    return 0;  // OpenImageIO refuses the attribute (an EXR string holds no NUL): nothing to read
  }
  skin::fuzz::expectRejectionOnly([&] { (void)skin::readMapBundle(path); });
  return 0;
}
