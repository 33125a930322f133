#pragma once
// What the camera emulators photograph: the simulated subject (core/sim) under the LED weights
// the sphere shows while a shutter is open, with the scene's effects and nothing else. One render
// per light state is shared by all cameras (cached); each camera's viewpoint is its own window on
// it (a shifted crop, not a perspective view). Plain C++.
#include <cstdint>
#include <list>
#include <mutex>
#include <string>

#include "core/io/image_io.h"
#include "core/sim/scene.h"
#include "core/skin/skin_model.h"
#include "hardware/camera/emulated_camera.h"

namespace skin::camera {

class EmulatorScene {
 public:
  // The scene's subject, rig, camera and effects; its `lighting` is replaced per shot. The
  // exposure reference is the rig's broadband light at 90 % drive: a white there reaches the
  // camera's white level at ISO 100, 1/125 s, f/5.6.
  explicit EmulatorScene(Scene scene, int viewpoints = 9);

  // The encoded file (JPEG, or a 16-bit TIFF for raw) for one request; thread-safe.
  std::string render(const ShotRequest& request);
  ShotRenderer renderer() {
    return [this](const ShotRequest& r) { return render(r); };
  }
  int simulatorRuns() const;  // cache misses

 private:
  struct Frame {
    std::string key;
    Image image;
  };
  const Image& frame(const LightWeights& light, double exposure);  // called with mutex_ held
  Image view(const Image& full, int viewpoint, bool liveView) const;
  std::string encode(const Image& image, bool raw, std::uint64_t sequence) const;

  Scene scene_;
  SkinModel model_;
  MapBundle subject_;
  int viewpoints_;
  std::string exposureLight_;
  mutable std::mutex mutex_;
  std::list<Frame> cache_;  // most recent first
  int runs_ = 0;
};

}  // namespace skin::camera
