#pragma once
// The parameter-map bundle: one multi-channel float EXR with channels Cm, betam, Ch, Che (a
// fraction of Ch), Che_total, mask, residual_dE and optional extras; its metadata (JSON in the
// `skinstudio:metadata` attribute) records the format version, the hashes of the model
// configuration, LUT and rig, the SHA-256 of each input file, method, mode and software version.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/io/image_io.h"

namespace skin {

struct MapBundle {
  static constexpr int kVersion = 1;
  int width = 0, height = 0;
  // Channel name → values (width·height). The standard ones always exist after create().
  std::map<std::string, std::vector<float>> channels;
  nlohmann::json metadata = nlohmann::json::object();

  static MapBundle create(int width, int height);  // standard channels, zero-filled
  std::vector<float>& channel(const std::string& name);
  const std::vector<float>& channel(const std::string& name) const;
  std::size_t pixelCount() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
};

inline const std::vector<std::string>& standardMapChannels() {
  static const std::vector<std::string> names = {"Cm",        "betam", "Ch",         "Che",
                                                 "Che_total", "mask",  "residual_dE"};
  return names;
}

// One channel as a single-channel image (e.g. "mask", for compareImages or a mask file).
// Throws naming the channel when the bundle has none of that name.
Image channelImage(const MapBundle& bundle, const std::string& channel);

// Float32 EXR, lossless; reads back bit-exactly. Atomic write.
void writeMapBundle(const std::filesystem::path& path, const MapBundle& bundle);
// Throws skin::Error naming the file when it is not a bundle, a channel is missing, or the
// version is unknown.
MapBundle readMapBundle(const std::filesystem::path& path);

}  // namespace skin
