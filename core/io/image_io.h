#pragma once
// Images through OpenImageIO: EXR, TIFF (8/16/32-bit), PNG, JPEG, and camera raw (CR2, DNG, ...)
// through OIIO's raw reader with linear camera-native output. Pixels are float, interleaved.
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace skin {

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<std::string> channelNames;
  std::vector<float> pixels;                      // row-major, interleaved
  std::map<std::string, std::string> attributes;  // string metadata (EXR header, ...)

  std::size_t pixelCount() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  float& at(std::size_t pixel, int c) {
    return pixels[pixel * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)];
  }
  float at(std::size_t pixel, int c) const {
    return pixels[pixel * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)];
  }
  int channelIndex(const std::string& name) const;  // -1 when absent
};

// Throws skin::Error naming the file: missing, unsupported format, unreadable or truncated.
Image readImage(const std::filesystem::path& path);
// The width and height in the file's header, without reading the pixels; errors as readImage.
std::pair<int, int> readImageSize(const std::filesystem::path& path);

enum class PixelFormat { Float32, Half, UInt16, UInt8 };

// Atomic: written to a temporary file with the same extension next to the target, then renamed.
// The format follows the extension; integer formats clamp to [0, 1].
void writeImage(const std::filesystem::path& path, const Image& image,
                PixelFormat format = PixelFormat::Float32);

// How the pixel values of an input encode light (never guessed).
enum class InputEncoding {
  Linear,  // linear camera RGB (EXR, RAW)
  Srgb,    // sRGB-encoded (PNG/JPEG photographs)
  Camera,  // camera RGB with the rig's per-channel response: value = linear^γ
};
InputEncoding parseInputEncoding(std::string_view);  // "linear" | "srgb" | "camera"
std::string_view inputEncodingName(InputEncoding);

}  // namespace skin
