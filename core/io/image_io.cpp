#include "core/io/image_io.h"

#include <OpenImageIO/imageio.h>
#include <unistd.h>
#include <random>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

int Image::channelIndex(const std::string& name) const {
  for (std::size_t c = 0; c < channelNames.size(); ++c)
    if (channelNames[c] == name) return static_cast<int>(c);
  return -1;
}

namespace {

// Bounds on what a header may claim before anything is allocated: a PNG header can claim
// 100000 × 100000 pixels in a 100-byte file. 2^28 pixels is ten times the rig's 24 MP frames.
constexpr long long kMaxImagePixels = 1LL << 28;
constexpr int kMaxImageChannels = 64;

void requireSaneImageSpec(const OIIO::ImageSpec& spec, const std::string& file) {
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    fail(file, ": image has no pixels");
  if (static_cast<long long>(spec.width) * spec.height > kMaxImagePixels)
    fail(file, ": ", spec.width, " × ", spec.height, " pixels is more than the ", kMaxImagePixels,
         " an image may have");
  if (spec.nchannels > kMaxImageChannels)
    fail(file, ": ", spec.nchannels, " channels is more than the ", kMaxImageChannels,
         " an image may have");
  // skinstudio's images cover their whole frame; a data window that differs from the display
  // window (an EXR edited to claim more rows than it stores) would be read as another image.
  if (spec.x != spec.full_x || spec.y != spec.full_y || spec.width != spec.full_width ||
      spec.height != spec.full_height || spec.depth > 1)
    fail(file, ": data window ", spec.width, " × ", spec.height, " at (", spec.x, ", ", spec.y,
         ") is not the display window ", spec.full_width, " × ", spec.full_height, " at (",
         spec.full_x, ", ", spec.full_y, ")");
}

}  // namespace

namespace {

// The file opened for reading with its header checked (camera raw as linear camera-native
// values: no auto brightening, no white balance or matrix).
std::unique_ptr<OIIO::ImageInput> openImage(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(file, ": no such file");
  if (std::filesystem::is_directory(path, ec)) fail(file, ": is a directory, not an image");
  if (!std::filesystem::is_regular_file(path, ec))
    fail(file, ": is not a regular file (a device, FIFO or socket)");
  OIIO::ImageSpec config;
  config.attribute("raw:ColorSpace", "raw");
  config.attribute("raw:auto_bright", 0);
  config.attribute("raw:use_camera_wb", 0);
  config.attribute("raw:use_camera_matrix", 0);
  auto in = OIIO::ImageInput::open(file, &config);
  if (!in) {
    std::string why = OIIO::geterror();
    if (why.empty()) why = "unsupported or unreadable image format";
    fail(file, ": cannot read image (", why, ")");
  }
  requireSaneImageSpec(in->spec(), file);
  return in;
}

}  // namespace

std::pair<int, int> readImageSize(const std::filesystem::path& path) {
  const auto in = openImage(path);
  return {in->spec().width, in->spec().height};
}

Image readImage(const std::filesystem::path& path) {
  const std::string file = path.string();
  auto in = openImage(path);
  const OIIO::ImageSpec& spec = in->spec();
  Image img;
  img.width = spec.width;
  img.height = spec.height;
  img.channels = spec.nchannels;
  for (int c = 0; c < spec.nchannels; ++c) img.channelNames.push_back(spec.channel_name(c));
  for (const auto& p : spec.extra_attribs)
    if (p.type() == OIIO::TypeString) img.attributes[p.name().string()] = p.get_string();
  resizeLarge(img.pixels, img.pixelCount() * static_cast<std::size_t>(img.channels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeFloat, img.pixels.data()))
    fail(file, ": cannot read the pixels (", in->geterror(), ")");
  in->close();
  return img;
}

void writeImage(const std::filesystem::path& path, const Image& image, PixelFormat format) {
  const std::string file = path.string();
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0)
    fail(file, ": refusing to write an empty image");
  if (image.pixels.size() != image.pixelCount() * static_cast<std::size_t>(image.channels))
    fail(file, ": pixel buffer does not match the image size");
  requireWritableTarget(path);
  const std::filesystem::path tmp = temporarySiblingPath(path);
  std::error_code ec;
  auto out = OIIO::ImageOutput::create(file);
  if (!out) fail(file, ": no writer for this file type (", OIIO::geterror(), ")");
  const OIIO::TypeDesc type = format == PixelFormat::Float32  ? OIIO::TypeFloat
                              : format == PixelFormat::Half   ? OIIO::TypeHalf
                              : format == PixelFormat::UInt16 ? OIIO::TypeUInt16
                                                              : OIIO::TypeUInt8;
  OIIO::ImageSpec spec(image.width, image.height, image.channels, type);
  spec.channelnames = image.channelNames;
  if (static_cast<int>(spec.channelnames.size()) != image.channels) spec.default_channel_names();
  const int alpha = image.channelIndex("A");
  spec.alpha_channel = alpha;
  for (const auto& [k, v] : image.attributes) spec.attribute(k, v);
  if (std::string(out->format_name()) == "openexr") {
    spec.attribute("compression", "zip");
    // OpenImageIO stamps EXR files with the time of writing unless a DateTime is given; an empty
    // one is written as none, so that the same inputs give the same bytes (a batch run on a
    // cluster ends identical to one on this machine).
    if (!image.attributes.count("DateTime")) spec.attribute("DateTime", "");
  }
  if (!out->open(tmp.string(), spec)) {
    // Some writers create the file before they refuse the data (PNG with seven channels).
    const std::string why = out->geterror();
    std::filesystem::remove(tmp, ec);
    fail(file, ": cannot write this image as ", out->format_name(), " (", why, ")");
  }
  const bool ok = out->write_image(OIIO::TypeFloat, image.pixels.data());
  const std::string err = ok ? std::string() : out->geterror();
  const bool closed = out->close();
  if (!ok || !closed) {
    std::filesystem::remove(tmp, ec);
    fail(file, ": write failed (", err.empty() ? out->geterror() : err, ")");
  }
  commitTemporaryFile(tmp, path);
}

InputEncoding parseInputEncoding(std::string_view s) {
  if (s == "linear") return InputEncoding::Linear;
  if (s == "srgb") return InputEncoding::Srgb;
  if (s == "camera") return InputEncoding::Camera;
  fail("input encoding '", s, "': expected linear, srgb or camera");
}

std::string_view inputEncodingName(InputEncoding e) {
  switch (e) {
    case InputEncoding::Linear:
      return "linear";
    case InputEncoding::Srgb:
      return "srgb";
    case InputEncoding::Camera:
      return "camera";
  }
  return "linear";
}

}  // namespace skin
