// A false-colour map's colormap CSV (index,r,g,b; readScalarMap with a colormap file) on any
// bytes, inverted over a fixed 3 × 2 RGB image.
#include "core/fit/antera.h"

#include "core/io/image_io.h"
#include "tests/fuzz/fuzz_image_threads.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

const std::filesystem::path& image() {
  static const std::filesystem::path path = [] {
    skin::Image img;
    img.width = 3;
    img.height = 2;
    img.channels = 3;
    img.channelNames = {"R", "G", "B"};
    img.pixels = {0, 0, 1, 0, 1, 1, 1, 1, 0, 1, 0, 0, 0.5f, 0.5f, 0.5f, 0, 0, 0};
    const auto p = skin::fuzz::scratch() / "map.png";
    skin::writeImage(p, img, skin::PixelFormat::UInt8);
    return p;
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  skin::ScalarMapSpec spec;
  spec.path = image().string();
  spec.colormap = skin::fuzz::writeScratch("colormap.csv", skin::fuzz::asText(data, size)).string();
  spec.min = 0.1;
  spec.max = 0.4;
  skin::fuzz::expectRejectionOnly([&] { (void)skin::readScalarMap(spec); });
  return 0;
}
