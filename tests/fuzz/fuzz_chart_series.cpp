// readChartSeries on any bytes as manifest.json, in a folder with four small shots under the names
// `simulate chart-series` gives them; the chart is placed by corners (no detection), so the time
// goes to the manifest and the sampling of the shots it names.
#include "core/calib/response.h"

#include "core/io/image_io.h"
#include "tests/fuzz/fuzz_image_threads.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

const std::filesystem::path& folder() {
  static const std::filesystem::path dir = [] {
    const auto d = skin::fuzz::scratch() / "series";
    std::filesystem::create_directories(d);
    skin::Image img;
    img.width = 48;
    img.height = 32;
    img.channels = 3;
    img.channelNames = {"R", "G", "B"};
    for (const char* name : {"W57-1000.exr", "W57-500.exr", "Red-1000.exr", "Red-500.exr"}) {
      img.pixels.clear();
      for (int p = 0; p < img.width * img.height; ++p)
        for (int c = 0; c < 3; ++c)
          img.pixels.push_back(static_cast<float>((p * 7 + c * 13) % 97) / 120.0f);
      skin::writeImage(d / name, img, skin::PixelFormat::Float32);
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto manifest =
      skin::fuzz::writeScratch("series/manifest.json", skin::fuzz::asText(data, size));
  (void)folder();
  const std::array<double, 8> corners = {4, 4, 44, 4, 44, 28, 4, 28};
  skin::fuzz::expectRejectionOnly([&] { (void)skin::readChartSeries(manifest, corners); });
  return 0;
}
