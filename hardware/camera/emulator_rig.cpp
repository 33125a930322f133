#include "hardware/camera/emulator_rig.h"

#include <cstdio>

#include "core/util/error.h"
#include "hardware/capture/rig_connection.h"
#include "hardware/led/protocol.h"
#include "hardware/led/sphere_presets.h"

namespace skin::camera {

Scene defaultEmulatorScene() {
  Scene scene;
  scene.subject.kind = "face";
  scene.subject.width = 600;
  scene.subject.height = 400;
  scene.effects = {Effect::Noise, Effect::Clipping};
  scene.camera.format = "jpg";
  return scene;
}

void EmulatorRigSpec::check() const {
  if (count < 1 || count > 64) fail("camera emulators: --count must be 1..64, got ", count);
  if (serialPrefix.empty() || serialPrefix.size() > 32 ||
      serialPrefix.find_first_of("/ \t\r\n") != std::string::npos)
    fail("camera emulators: serialPrefix '", serialPrefix,
         "' is empty, longer than 32 or has '/' or a space");
  for (const auto& [camera, f] : faults) {
    if (camera < 0 || camera >= count)
      fail("camera emulators: faults for camera ", camera + 1, " of ", count);
    f.check();
  }
}

EmulatorRig::EmulatorRig(EmulatorRigSpec spec) : spec_(std::move(spec)) {
  spec_.check();
  scene_ = std::make_unique<EmulatorScene>(spec_.scene, spec_.count);
  // Without an LED emulator the sphere shows the D65 metamer preset throughout (§4.1).
  const led::SpherePresets presets = led::spherePresets(spec_.scene.rig);
  for (int c = 0; c < kLightChannels; ++c)
    if (auto it = presets.d65m.find(led::kChannels[static_cast<std::size_t>(c)]);
        it != presets.d65m.end())
      fixedLight_[static_cast<std::size_t>(c)] = it->second;
  if (spec_.led)
    led_ =
        std::make_unique<led::PtyEmulator>(led::FirmwareOptions{}, led::FaultSpec{}, spec_.ledLink);
  for (int i = 0; i < spec_.count; ++i) {
    EmulatedCameraSpec c;
    char serial[32];
    std::snprintf(serial, sizeof serial, "%s%04d", spec_.serialPrefix.c_str(), i + 1);
    c.serial = serial;
    c.canon = spec_.canon;
    c.model = spec_.canon ? "Canon EOS 800D" : "skinstudio emulated camera";
    c.viewpoint = i;
    if (auto it = spec_.faults.find(i); it != spec_.faults.end()) c.faults = it->second;
    cameras_.push_back(
        std::make_unique<EmulatedCamera>(c, scene_->renderer(), [this] { return light(); }));
    const std::uint16_t port =
        spec_.basePort ? static_cast<std::uint16_t>(spec_.basePort + i) : std::uint16_t{0};
    servers_.push_back(std::make_unique<PtpIpServer>(*cameras_.back(), port, spec_.log));
    servers_.back()->start();
  }
  if (led_) {
    // The controller's camera outputs: camera k's shutter opens at its X-sync, under the
    // levels lit at that instant.
    led_->setShutterListener([this](int k, const std::array<std::uint32_t, led::kChannelCount>& l) {
      if (k < 0 || k >= count()) return;
      LightWeights w{};
      for (int c = 0; c < kLightChannels; ++c)
        w[static_cast<std::size_t>(c)] = l[static_cast<std::size_t>(c)] / double(led::kMaxLevel);
      camera(k).openShutter(w);
    });
    ledThread_ = std::thread([this] { led_->serve(ledStop_, spec_.log); });
  }
}

EmulatorRig::~EmulatorRig() {
  for (auto& s : servers_) s->stop();
  if (ledThread_.joinable()) {
    ledStop_ = true;
    ledThread_.join();
  }
  servers_.clear();
  cameras_.clear();
}

std::vector<std::string> EmulatorRig::ports() const {
  std::vector<std::string> out;
  for (const auto& s : servers_) out.push_back(s->portString());
  return out;
}

void EmulatorRig::setLight(const LightWeights& light) {
  if (led_) fail("camera emulators: the light follows the LED emulator");
  std::lock_guard lock(lightMutex_);
  fixedLight_ = light;
}

LightWeights EmulatorRig::light() const {
  if (!led_) {
    std::lock_guard lock(lightMutex_);
    return fixedLight_;
  }
  LightWeights w{};
  const auto levels = led_->levels();
  for (int c = 0; c < kLightChannels; ++c)
    w[static_cast<std::size_t>(c)] = levels[static_cast<std::size_t>(c)] / double(led::kMaxLevel);
  return w;
}

namespace {

class BuiltInEmulatorRig : public capture::BuiltInRig {
 public:
  explicit BuiltInEmulatorRig(EmulatorRigSpec spec)
      : whiteLevel_(spec.scene.camera.whiteLevel), rig_(std::move(spec)) {}
  std::vector<std::string> ports() const override { return rig_.ports(); }
  std::string ledDevice() const override { return rig_.ledDevice(); }
  double whiteLevel() const override { return whiteLevel_; }

 private:
  double whiteLevel_;
  EmulatorRig rig_;
};

}  // namespace

void registerEmulatorRig() {
  capture::setBuiltInRigFactory([](const capture::BuiltInRigRequest& r) {
    EmulatorRigSpec spec;
    spec.count = r.count;
    spec.scene = r.scene ? *r.scene : defaultEmulatorScene();
    spec.led = true;
    spec.log = r.log;
    return std::unique_ptr<capture::BuiltInRig>(new BuiltInEmulatorRig(std::move(spec)));
  });
}

}  // namespace skin::camera
