#include "hardware/camera/emulator_scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/sim/simulate.h"
#include "core/sim/subject.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"

namespace skin::camera {
namespace {

constexpr const char* kLedNames[kLightChannels] = {"W27", "W40", "W57", "Red", "Green", "Blue"};
constexpr int kLiveViewWidth = 640;
constexpr std::size_t kCachedFrames = 4;

std::string weightsText(const LightWeights& light) {
  std::ostringstream o;
  o.precision(6);
  for (int i = 0; i < kLightChannels; ++i) o << (i ? "," : "") << kLedNames[i] << "=" << light[i];
  return o.str();
}

}  // namespace

EmulatorScene::EmulatorScene(Scene scene, int viewpoints)
    : scene_(std::move(scene)), viewpoints_(std::max(1, viewpoints)) {
  subject_ = makeSubject(scene_.subject);
  LightWeights reference{};
  const auto weights = scene_.rig.broadbandWeights();
  for (int i = 0; i < kLightChannels; ++i)
    if (auto it = weights.find(kLedNames[i]); it != weights.end()) reference[i] = 0.9 * it->second;
  exposureLight_ = weightsText(reference);
}

int EmulatorScene::simulatorRuns() const {
  std::lock_guard lock(mutex_);
  return runs_;
}

const Image& EmulatorScene::frame(const LightWeights& light, double exposure) {
  std::ostringstream key;
  key.precision(5);
  key << weightsText(light) << "@" << exposure;
  for (auto it = cache_.begin(); it != cache_.end(); ++it)
    if (it->key == key.str()) {
      cache_.splice(cache_.begin(), cache_, it);
      return cache_.front().image;
    }
  Image image;
  double total = 0;
  for (double w : light) total += std::max(0.0, w);
  if (total <= 0) {
    // The sphere is dark: a black frame (read noise aside, which a dark frame would show).
    image.width = subject_.width;
    image.height = subject_.height;
    image.channels = 3;
    image.channelNames = {"R", "G", "B"};
    image.pixels.assign(image.pixelCount() * 3, 0.0f);
  } else {
    Scene shot = scene_;
    shot.lighting = weightsText(light);
    shot.camera.exposureLight = exposureLight_;
    shot.camera.whiteLevel = scene_.camera.whiteLevel * exposure;
    shot.noiseSeed = scene_.noiseSeed + static_cast<std::uint64_t>(runs_);
    SimResult result = simulate(shot, model_, subject_);
    image = std::move(result.shots.front().image);
  }
  ++runs_;
  cache_.push_front({key.str(), std::move(image)});
  if (cache_.size() > kCachedFrames) cache_.pop_back();
  return cache_.front().image;
}

Image EmulatorScene::view(const Image& full, int viewpoint, bool liveView) const {
  // Viewpoint v of n: a window 8/9 of the width, shifted across the frame.
  const int width = std::max(1, full.width * 8 / 9);
  const int shift =
      viewpoints_ > 1 ? (full.width - width) * (viewpoint % viewpoints_) / (viewpoints_ - 1) : 0;
  const int step = liveView ? std::max(1, (width + kLiveViewWidth - 1) / kLiveViewWidth) : 1;
  Image out;
  out.width = width / step;
  out.height = full.height / step;
  out.channels = 3;
  out.channelNames = {"R", "G", "B"};
  out.pixels.assign(out.pixelCount() * 3, 0.0f);
  const float norm = 1.0f / static_cast<float>(step * step);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      for (int c = 0; c < 3; ++c) {
        float sum = 0;
        for (int dy = 0; dy < step; ++dy)
          for (int dx = 0; dx < step; ++dx) {
            const auto p =
                static_cast<std::size_t>(y * step + dy) * static_cast<std::size_t>(full.width) +
                static_cast<std::size_t>(shift + x * step + dx);
            sum += full.at(p, std::min(c, full.channels - 1));
          }
        out.at(static_cast<std::size_t>(y) * static_cast<std::size_t>(out.width) +
                   static_cast<std::size_t>(x),
               c) = sum * norm;
      }
  return out;
}

std::string EmulatorScene::encode(const Image& image, bool raw, std::uint64_t sequence) const {
  // Through OpenImageIO like every image file of the project; a private temporary file.
  const auto dir = std::filesystem::temp_directory_path();
  const auto path =
      temporarySiblingPath(dir / concat("skinstudio-shot-", sequence, raw ? ".tif" : ".jpg"));
  struct Remove {  // on every way out
    const std::filesystem::path& path;
    ~Remove() {
      std::error_code ignored;
      std::filesystem::remove(path, ignored);
    }
  } remove{path};
  writeImage(path, image, raw ? PixelFormat::UInt16 : PixelFormat::UInt8);
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.empty()) fail("camera emulator: encoding a shot failed (", path.string(), ")");
  return bytes;
}

std::string EmulatorScene::render(const ShotRequest& request) {
  Image picture;
  {
    std::lock_guard lock(mutex_);
    picture = view(frame(request.light, request.exposure), request.viewpoint, request.liveView);
  }
  return encode(picture, request.raw && !request.liveView, request.sequence);
}

}  // namespace skin::camera
