#include "hardware/camera/emulated_camera.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>

#include "core/util/error.h"
#include "core/util/parse.h"
#include "hardware/camera/ptp.h"

#include "hardware/camera/emulated_camera_codes.h"

namespace skin::camera {

using namespace emulator_codes;

CameraFaults CameraFaults::parse(std::string_view text) {
  CameraFaults f;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find(',', at), text.size());
    const std::string item(text.substr(at, end - at));
    at = end + 1;
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos) fail("camera faults: expected KEY=VALUE, got '", item, "'");
    const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
    // Sizes take B, kB, MB, GB (decimal) and KiB, MiB, GiB; rates the same per "/s".
    auto bytes = [&](std::string v) {
      if (v.size() > 2 && v.substr(v.size() - 2) == "/s") v.resize(v.size() - 2);
      static const std::vector<std::pair<std::string, double>> units = {
          {"GiB", 1073741824.0}, {"MiB", 1048576.0}, {"KiB", 1024.0}, {"GB", 1e9},
          {"MB", 1e6},           {"kB", 1e3},        {"B", 1.0}};
      double scale = 1;
      for (const auto& [suffix, factor] : units)
        if (v.size() > suffix.size() && v.substr(v.size() - suffix.size()) == suffix) {
          v.resize(v.size() - suffix.size());
          scale = factor;
          break;
        }
      const double n = parseNumber(v, "camera faults: " + key);
      if (!(n >= 0)) fail("camera faults: ", key, " must not be negative, got '", value, "'");
      return n * scale;
    };
    // A byte count: casting a double beyond 2^64 is undefined.
    auto count = [&](double n) {
      if (!(n < 0x1p64)) fail("camera faults: ", key, "='", value, "' is too large");
      return static_cast<std::uint64_t>(n);
    };
    if (key == "hang-after-bytes")
      f.hangAfterBytes = count(bytes(value));
    else if (key == "rate")
      f.bytesPerSecond = bytes(value);
    else if (key == "card")
      f.cardBytes = count(bytes(value));
    else
      fail("camera faults: unknown key '", key, "' (hang-after-bytes, rate, card)");
  }
  f.check();
  return f;
}

void CameraFaults::check() const {
  if (!(bytesPerSecond >= 0 && bytesPerSecond < 1e15))
    fail("camera faults: bytesPerSecond = ", bytesPerSecond, " is not in 0..1e15");
}

void EmulatedCameraSpec::check() const {
  // The serial is a file-name token of the sessions (camera folders are named after it).
  if (serial.empty() || serial.size() > 64 ||
      serial.find_first_of("/\\ \t\r\n") != std::string::npos)
    fail("emulated camera: serial '", serial, "' is empty, longer than 64 or has '/' or a space");
  if (model.empty()) fail("emulated camera: model is empty");
  if (viewpoint < 0 || viewpoint > 63)
    fail("emulated camera: viewpoint = ", viewpoint, " is not in 0..63");
  faults.check();
}

EmulatedCamera::EmulatedCamera(EmulatedCameraSpec spec, ShotRenderer renderer, LightSource light)
    : spec_(std::move(spec)), renderer_(std::move(renderer)), light_(std::move(light)) {
  spec_.check();
  objects_[kDcim] = {0, Association, "DCIM", {}, true};
  objects_[kFolder] = {kDcim, Association, spec_.canon ? "100CANON" : "100EMU", {}, true};
  auto enumeration = [](std::uint16_t type, std::uint32_t value, std::vector<std::uint32_t> v) {
    Property p;
    p.type = type;
    p.value = value;
    p.values = std::move(v);
    return p;
  };
  properties_[BatteryLevel] = {UInt8, false, 100, {}, 0, 100, 1};
  properties_[WhiteBalance] = enumeration(UInt16, 4, {1, 2, 4, 5, 6});
  properties_[FNumber] = enumeration(UInt16, 560, {400, 560, 800, 1100});
  properties_[FocusMode] = enumeration(UInt16, 1, {1, 2});
  properties_[ExposureTime] = enumeration(UInt32, 80, {25, 40, 80, 167, 333, 10000});
  properties_[ExposureProgramMode] = enumeration(UInt16, 1, {1, 2, 3, 4});
  properties_[ExposureIndex] = enumeration(UInt16, 100, {100, 200, 400, 800, 1600});
  properties_[SupportedStreams] = {UInt32, false, 1, {1}, 0, 0, 1};
  properties_[EnabledStreams] = enumeration(UInt32, 0, {0, 1});

  eos_ = {{EosAperture, kEosF56},
          {EosShutterSpeed, kEosTv125},
          {EosIso, kEosIso100},
          {EosFocusMode, 3},
          {EosWhiteBalance, 1},
          {EosBattery, 2},
          {EosAvailableShots, 999},
          {EosCaptureDestination, 2},
          {EosImageFormat, kEosJpegLargeFine},
          {EosEvfOutputDevice, 1},
          {EosEvfMode, 0}};
  eosLists_ = {{EosIso, {0x48, 0x50, 0x58, 0x60, 0x68}},
               {EosAperture, {0x28, 0x30, 0x38, 0x40}},
               {EosShutterSpeed, {0x68, 0x6D, 0x70, 0x78}},
               {EosWhiteBalance, {0, 1, 2, 3, 4, 5, 6}},
               {EosCaptureDestination, {2, 4}},
               {EosImageFormat, {kEosJpegLargeFine, kEosRaw, kEosRawJpeg}}};
  renderThread_ = std::thread([this] { renderLoop(); });
}

EmulatedCamera::~EmulatedCamera() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  renderWake_.notify_all();
  renderThread_.join();
}

void EmulatedCamera::resetSession() {
  std::lock_guard lock(mutex_);
  sessionOpen_ = false;
  eosFirstEvent_ = true;
  eosRecords_.clear();
  events_.clear();
}

std::vector<EmulatedCamera::Event> EmulatedCamera::takeEvents() {
  std::lock_guard lock(mutex_);
  return std::exchange(events_, {});
}

double EmulatedCamera::sendDelaySeconds(std::size_t bytes) {
  std::lock_guard lock(mutex_);
  bytesSent_ += bytes;
  if (spec_.faults.hangAfterBytes > 0 && bytesSent_ >= spec_.faults.hangAfterBytes)
    hung_.store(true);
  return spec_.faults.bytesPerSecond > 0 ? static_cast<double>(bytes) / spec_.faults.bytesPerSecond
                                         : 0.0;
}

std::uint64_t EmulatedCamera::usedBytes() const {
  std::uint64_t used = 0;
  for (const auto& [h, o] : objects_) used += o.data.size();
  return used;
}

std::uint64_t EmulatedCamera::capacity() const {
  return spec_.faults.cardBytes > 0 ? spec_.faults.cardBytes : kDefaultCard;
}

double EmulatedCamera::exposure() const {
  if (spec_.canon) {
    // 8 codes per stop: ISO up brightens, a faster shutter (higher code) and a smaller aperture
    // (higher code) darken.
    const double stops = (static_cast<double>(eos_.at(EosIso)) - kEosIso100) / 8.0 -
                         (static_cast<double>(eos_.at(EosShutterSpeed)) - kEosTv125) / 8.0 -
                         (static_cast<double>(eos_.at(EosAperture)) - kEosF56) / 8.0;
    return std::exp2(stops);
  }
  const double iso = properties_.at(ExposureIndex).value;
  const double time = properties_.at(ExposureTime).value;
  const double f = properties_.at(FNumber).value / 100.0;
  return (iso / 100.0) * (time / 80.0) * (5.6 * 5.6) / (f * f);
}

std::vector<bool> EmulatedCamera::shotFormats() const {
  if (!spec_.canon) return {false};
  const std::uint32_t f = eos_.at(EosImageFormat);
  if (f == kEosRawJpeg) return {true, false};  // RAW+JPEG: two files, two events
  return {f == kEosRaw};
}

void EmulatedCamera::openShutter() {
  openShutter(light_ ? light_() : LightWeights{});
}

void EmulatedCamera::openShutter(const LightWeights& light) {
  {
    std::lock_guard lock(mutex_);
    queueShot(light);
  }
  renderWake_.notify_all();
}

void EmulatedCamera::queueShot(const LightWeights& light) {
  ShotRequest request;
  request.light = light;
  request.viewpoint = spec_.viewpoint;
  request.exposure = exposure();
  request.sequence = ++sequence_;
  for (bool raw : shotFormats()) {
    request.raw = raw;
    renderQueue_.push_back(request);
  }
}

bool EmulatedCamera::waitForRenders(double seconds) {
  std::unique_lock lock(mutex_);
  return renderDone_.wait_for(lock, std::chrono::duration<double>(seconds),
                              [&] { return renderQueue_.empty() && rendering_ == 0; });
}

void EmulatedCamera::renderLoop() {
  std::unique_lock lock(mutex_);
  for (;;) {
    renderWake_.wait(lock, [&] { return stopping_ || !renderQueue_.empty(); });
    if (stopping_) return;
    ShotRequest request = renderQueue_.front();
    renderQueue_.pop_front();
    ++rendering_;
    lock.unlock();
    try {
      finishShot(request);
    } catch (const std::exception& e) {
      // A shot that cannot be rendered is lost, as on a camera that failed to write it.
      std::fprintf(stderr, "skinstudio: camera %s: shot %llu lost: %s\n", spec_.serial.c_str(),
                   static_cast<unsigned long long>(request.sequence), e.what());
    }
    lock.lock();
    --rendering_;
    renderDone_.notify_all();
  }
}

void EmulatedCamera::finishShot(ShotRequest request) {
  std::string data = renderer_(request);
  char name[32];
  std::snprintf(name, sizeof name, "IMG_%04llu.%s",
                static_cast<unsigned long long>(request.sequence % 10000),
                request.raw ? "TIF" : "JPG");
  const std::uint16_t format = request.raw ? Tiff : Jpeg;
  std::lock_guard lock(mutex_);
  const std::uint32_t handle = nextHandle_++;
  const bool toPc = spec_.canon && eos_.at(EosCaptureDestination) == 4;
  if (!toPc && usedBytes() + data.size() > capacity()) {
    // A full card: the shot is lost, as on a camera; the host is told.
    if (spec_.canon)
      eosRecords_ += record(EosPropValueChanged, Writer().u32(EosAvailableShots).u32(0).take());
    else
      events_.push_back({StoreFullEvent, 0, {kStorage}});
    return;
  }
  const std::uint32_t size = static_cast<std::uint32_t>(data.size());
  objects_[handle] = {kFolder, format, name, std::move(data), !toPc};
  ++captures_;
  if (!spec_.canon) {
    events_.push_back({ObjectAdded, 0, {handle}});
    events_.push_back({CaptureComplete, 0, {}});
  } else if (toPc) {
    // RequestObjectTransfer: oid@8, format@0x0c, size@0x14, name@0x1c (§2.3).
    Writer w;
    w.u32(handle).u16(format).bytes(std::string(6, '\0')).u32(size).bytes(std::string(4, '\0'));
    w.bytes(nulTerminated(name));
    eosRecords_ += record(EosRequestObjectTransfer, w.data());
  } else {
    // ObjectAddedEx: oid@8, storage@0x0c, format@0x10, size@0x1c, parent@0x20, name@0x28.
    Writer w;
    w.u32(handle).u32(kStorage).u16(format).bytes(std::string(10, '\0')).u32(size).u32(kFolder);
    w.bytes(std::string(4, '\0')).bytes(nulTerminated(name));
    eosRecords_ += record(EosObjectAddedEx, w.data());
  }
}

}  // namespace skin::camera
