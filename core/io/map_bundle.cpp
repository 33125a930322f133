#include "core/io/map_bundle.h"

#include "core/io/image_io.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/memory.h"

namespace skin {

MapBundle MapBundle::create(int width, int height) {
  if (width <= 0 || height <= 0) fail("map bundle needs a positive size, got ", width, "x", height);
  MapBundle b;
  b.width = width;
  b.height = height;
  for (const auto& n : standardMapChannels()) assignLarge(b.channels[n], b.pixelCount(), 0.0f);
  b.metadata = {
      {"format", "skinstudio-maps"}, {"version", kVersion}, {"software_version", SKIN_VERSION}};
  return b;
}

std::vector<float>& MapBundle::channel(const std::string& name) {
  auto it = channels.find(name);
  if (it == channels.end()) fail("map bundle has no channel '", name, "'");
  return it->second;
}

const std::vector<float>& MapBundle::channel(const std::string& name) const {
  auto it = channels.find(name);
  if (it == channels.end()) fail("map bundle has no channel '", name, "'");
  return it->second;
}

Image channelImage(const MapBundle& bundle, const std::string& channel) {
  Image img;
  img.width = bundle.width;
  img.height = bundle.height;
  img.channels = 1;
  img.channelNames = {"Y"};
  img.pixels = bundle.channel(channel);
  return img;
}

void writeMapBundle(const std::filesystem::path& path, const MapBundle& b) {
  Image img;
  img.width = b.width;
  img.height = b.height;
  // Standard channels first, in their documented order, then extras alphabetically.
  std::vector<std::string> order = standardMapChannels();
  for (const auto& [name, v] : b.channels)
    if (std::find(order.begin(), order.end(), name) == order.end()) order.push_back(name);
  img.channels = static_cast<int>(order.size());
  img.channelNames = order;
  resizeLarge(img.pixels, b.pixelCount() * order.size());
  for (std::size_t c = 0; c < order.size(); ++c) {
    const auto& v = b.channel(order[c]);
    if (v.size() != b.pixelCount())
      fail(path.string(), ": channel ", order[c], " has the wrong size");
    for (std::size_t p = 0; p < v.size(); ++p) img.pixels[p * order.size() + c] = v[p];
  }
  nlohmann::json meta = b.metadata;
  meta["format"] = "skinstudio-maps";
  meta["version"] = MapBundle::kVersion;
  img.attributes["skinstudio:metadata"] = jsonText(meta);
  writeImage(path, img, PixelFormat::Float32);
}

MapBundle readMapBundle(const std::filesystem::path& path) {
  const Image img = readImage(path);
  const std::string file = path.string();
  auto it = img.attributes.find("skinstudio:metadata");
  if (it == img.attributes.end())
    fail(file, ": not a skinstudio map bundle (no skinstudio:metadata)");
  MapBundle b;
  b.metadata = parseJson(it->second, file + ": skinstudio:metadata");
  if (!b.metadata.is_object()) fail(file, ": skinstudio:metadata must be a JSON object");
  if (b.metadata.value("format", "") != "skinstudio-maps")
    fail(file, ": metadata format is not skinstudio-maps");
  if (!b.metadata.contains("version") || b.metadata["version"] != MapBundle::kVersion)
    fail(file, ": map-bundle version ", b.metadata.value("version", 0), " is not supported");
  b.width = img.width;
  b.height = img.height;
  for (int c = 0; c < img.channels; ++c) {
    auto& v = b.channels[img.channelNames[static_cast<std::size_t>(c)]];
    v.resize(img.pixelCount());
    for (std::size_t p = 0; p < v.size(); ++p) v[p] = img.at(p, c);
  }
  for (const auto& n : standardMapChannels())
    if (!b.channels.count(n)) fail(file, ": map bundle lacks the channel '", n, "'");
  return b;
}

}  // namespace skin
