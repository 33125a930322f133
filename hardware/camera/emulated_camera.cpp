#include "hardware/camera/emulated_camera.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>

#include "core/util/error.h"
#include "core/util/parse.h"
#include "hardware/camera/ptp.h"

namespace skin::camera {
namespace {

using namespace ptp;

constexpr std::uint32_t kStorage = 0x00010001;
constexpr std::uint32_t kDcim = 1, kFolder = 2;  // association handles
constexpr std::uint64_t kDefaultCard = 32ull << 30;

// Generic PTP device properties (PTP 1.1 §13): the ones libgphoto2 shows as iso, shutterspeed,
// f-number, whitebalance, ... for a camera without a vendor extension.
enum GenericProp : std::uint16_t {
  BatteryLevel = 0x5001,
  WhiteBalance = 0x5005,
  FNumber = 0x5007,  // f-number × 100
  FocusMode = 0x500A,
  ExposureTime = 0x500D,  // 1/10000 s
  ExposureProgramMode = 0x500E,
  ExposureIndex = 0x500F,  // ISO
  SupportedStreams = 0x5020,
  EnabledStreams = 0x5021,
};

// Canon EOS properties (docs/hardware.md §2.3). The exposure codes step by 8 per stop.
enum EosProp : std::uint32_t {
  EosAperture = 0xD101,
  EosShutterSpeed = 0xD102,
  EosIso = 0xD103,
  EosFocusMode = 0xD108,
  EosWhiteBalance = 0xD109,
  EosBattery = 0xD111,
  EosAvailableShots = 0xD11B,
  EosCaptureDestination = 0xD11C,  // 2: card, 4: PC
  EosImageFormat = 0xD120,         // JPEG, RAW (a 16-bit TIFF here) or both
  EosEvfOutputDevice = 0xD1B0,
  EosEvfMode = 0xD1B1,
};
constexpr std::uint32_t kEosIso100 = 0x48, kEosF56 = 0x30, kEosTv125 = 0x70;
// EOS image formats as libgphoto2 packs them (ptp_unpack_EOS_ImageFormat).
constexpr std::uint32_t kEosJpegLargeFine = 0x0300, kEosRaw = 0x0C00, kEosRawJpeg = 0x0C03;

// The D120 value in a PropValueChanged record or a SetDevicePropValueEx: a count, then per
// format {0x10, type 1 JPEG | 6 RAW, size 0 = large, compression 3 = fine | 4 = RAW}, RAW first.
std::string eosImageFormatPayload(std::uint32_t code) {
  Writer w;
  const bool raw = (code & 0x0800) != 0, jpeg = code == kEosJpegLargeFine || code == kEosRawJpeg;
  w.u32((raw ? 1u : 0u) + (jpeg ? 1u : 0u));
  if (raw) w.u32(0x10).u32(6).u32(0).u32(4);
  if (jpeg) w.u32(0x10).u32(1).u32(0).u32(3);
  return w.take();
}
std::uint32_t eosImageFormatCode(Reader& in) {
  const std::uint32_t n = in.u32();
  bool raw = false, jpeg = false;
  for (std::uint32_t i = 0; i < n && i < 2; ++i) {
    in.u32();
    const std::uint32_t type = in.u32();
    in.u32();
    in.u32();
    raw = raw || type == 6;
    jpeg = jpeg || type == 1;
  }
  return raw && jpeg ? kEosRawJpeg : raw ? kEosRaw : kEosJpegLargeFine;
}

std::string record(std::uint32_t type, std::string_view payload) {
  Writer w;
  w.u32(static_cast<std::uint32_t>(8 + payload.size())).u32(type).bytes(payload);
  return w.take();
}

std::string nulTerminated(const std::string& s) {
  return s + std::string(1, '\0');
}

}  // namespace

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
  return f;
}

EmulatedCamera::EmulatedCamera(EmulatedCameraSpec spec, ShotRenderer renderer, LightSource light)
    : spec_(std::move(spec)), renderer_(std::move(renderer)), light_(std::move(light)) {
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

std::string EmulatedCamera::deviceInfo() const {
  Writer w;
  if (spec_.canon) {
    std::vector<std::uint16_t> ops = {GetDeviceInfo,
                                      OpenSession,
                                      CloseSession,
                                      GetStorageIDs,
                                      GetStorageInfo,
                                      GetObjectHandles,
                                      GetObjectInfo,
                                      GetObject,
                                      DeleteObject,
                                      GetPartialObject,
                                      EosGetStorageIDs,
                                      EosGetStorageInfo,
                                      EosSetDevicePropValueEx,
                                      EosSetRemoteMode,
                                      EosSetEventMode,
                                      EosGetEvent,
                                      EosTransferComplete,
                                      EosPcHddCapacity,
                                      EosSetUiLock,
                                      EosResetUiLock,
                                      EosRemoteReleaseOn,
                                      EosRemoteReleaseOff,
                                      EosGetViewFinderData};
    w.u16(100).u32(0x0B).u16(100).str("").u16(0).array16(ops);
    w.array16({ObjectAdded, 0xC181, 0xC186, 0xC189, 0xC18A}).array16({BatteryLevel});
    w.array16({Jpeg}).array16({Association, Jpeg, Tiff});
    w.str("Canon Inc.").str(spec_.model).str("3-1.0.0").str(spec_.serial);
  } else {
    std::vector<std::uint16_t> ops = {GetDeviceInfo,      OpenSession,        CloseSession,
                                      GetStorageIDs,      GetStorageInfo,     GetNumObjects,
                                      GetObjectHandles,   GetObjectInfo,      GetObject,
                                      DeleteObject,       InitiateCapture,    GetDevicePropDesc,
                                      GetDevicePropValue, SetDevicePropValue, GetPartialObject,
                                      GetStreamInfo,      GetStream};
    std::vector<std::uint16_t> props;
    for (const auto& [code, p] : properties_) props.push_back(code);
    w.u16(100).u32(0).u16(0).str("").u16(0).array16(ops);
    w.array16({ObjectAdded, StoreFullEvent, CaptureComplete}).array16(props);
    w.array16({Jpeg, Tiff}).array16({Association, Jpeg, Tiff});
    w.str("skinstudio").str(spec_.model).str("1.0").str(spec_.serial);
  }
  return w.take();
}

std::string EmulatedCamera::storageInfo() const {
  const std::uint64_t cap = capacity(), used = usedBytes();
  const std::uint64_t free = used >= cap ? 0 : cap - used;
  Writer w;
  w.u16(0x0004).u16(0x0002).u16(0x0000).u64(cap).u64(free);
  w.u32(static_cast<std::uint32_t>(std::min<std::uint64_t>(free / (4u << 20), 9999)));
  w.str("SD").str(spec_.serial);
  return w.take();
}

std::string EmulatedCamera::objectInfo(const Object& o) const {
  const bool folder = o.format == Association;
  Writer w;
  w.u32(kStorage).u16(o.format).u16(0).u32(static_cast<std::uint32_t>(o.data.size()));
  w.u16(folder ? 0 : Jpeg).u32(0).u32(0).u32(0).u32(0).u32(0).u32(folder ? 0 : 24);
  w.u32(o.parent).u16(folder ? 1 : 0).u32(0).u32(0);
  w.str(o.name).str("20261212T120000").str("20261212T120000").str("");
  return w.take();
}

std::string EmulatedCamera::propertyDescription(std::uint16_t code, const Property& p) const {
  Writer w;
  const auto type = static_cast<DataType>(p.type);
  w.u16(code).u16(p.type).u8(p.settable ? 1 : 0).value(type, p.value).value(type, p.value);
  if (p.values.empty()) {
    w.u8(1).value(type, p.min).value(type, p.max).value(type, p.step);
  } else {
    w.u8(2).u16(static_cast<std::uint16_t>(p.values.size()));
    for (auto v : p.values) w.value(type, v);
  }
  return w.take();
}

std::string EmulatedCamera::propertyRecord(std::uint32_t code, std::uint32_t value) const {
  if (code == EosImageFormat)
    return record(EosPropValueChanged,
                  Writer().u32(code).bytes(eosImageFormatPayload(value)).take());
  return record(EosPropValueChanged, Writer().u32(code).u32(value).take());
}

std::string EmulatedCamera::canonPropertyDump() const {
  std::string out;
  for (const auto& [code, value] : eos_) {
    out += propertyRecord(code, value);
    if (auto it = eosLists_.find(code); it != eosLists_.end()) {
      Writer w;
      w.u32(code).u32(3).u32(static_cast<std::uint32_t>(it->second.size()));
      for (auto v : it->second)
        if (code == EosImageFormat)
          w.bytes(eosImageFormatPayload(v));  // each value is an ImageFormat structure
        else
          w.u32(v);
      out += record(EosAvailListChanged, w.data());
    }
  }
  return out;
}

EmulatedCamera::Reply EmulatedCamera::handle(const Operation& op) {
  if (spec_.canon) {
    bool handled = false;
    Reply r = canon(op, handled);
    if (handled) return r;
  }
  return standard(op);
}

EmulatedCamera::Reply EmulatedCamera::canon(const Operation& op, bool& handled) {
  handled = true;
  auto param = [&](std::size_t i) { return i < op.params.size() ? op.params[i] : 0u; };
  switch (op.code) {
    case EosSetRemoteMode:
    case EosSetEventMode:
    case EosPcHddCapacity:
    case EosSetUiLock:
    case EosResetUiLock:
    case EosRemoteReleaseOff:
      return {};
    case EosGetStorageIDs:
      return {Ok, {}, Writer().array32({kStorage}).take()};
    case EosGetStorageInfo: {
      std::lock_guard lock(mutex_);
      return {Ok, {}, storageInfo()};
    }
    case EosGetEvent: {
      std::lock_guard lock(mutex_);
      std::string data;
      if (eosFirstEvent_) {
        data = canonPropertyDump();
        eosFirstEvent_ = false;
      } else {
        data = std::exchange(eosRecords_, {});
      }
      return {Ok, {}, data + record(0, {})};
    }
    case EosSetDevicePropValueEx: {
      Reader in(op.dataIn, "SetDevicePropValueEx data");
      in.u32();
      const std::uint32_t code = in.u32();
      const std::uint32_t value = code == EosImageFormat ? eosImageFormatCode(in) : in.u32();
      std::lock_guard lock(mutex_);
      auto it = eos_.find(code);
      if (it == eos_.end()) return {DevicePropNotSupported, {}, {}};
      if (auto l = eosLists_.find(code); l != eosLists_.end()) {
        bool listed = false;
        for (auto v : l->second) listed = listed || v == value;
        if (!listed) return {InvalidDevicePropValue, {}, {}};
      }
      it->second = value;
      eosRecords_ += propertyRecord(code, value);
      return {};
    }
    case EosRemoteReleaseOn:
      // 1: half press (focus); 2 or 3: full press, the shutter opens.
      if (param(0) == 2 || param(0) == 3) {
        {
          std::lock_guard lock(mutex_);
          if (eos_.at(EosCaptureDestination) != 4 && usedBytes() >= capacity())
            return {StoreFull, {}, {}};
        }
        openShutter();
      }
      return {};
    case EosTransferComplete: {
      std::lock_guard lock(mutex_);
      auto it = objects_.find(param(0));
      if (it != objects_.end() && !it->second.onCard) objects_.erase(it);
      return {};
    }
    case EosGetViewFinderData: {
      ShotRequest request;
      {
        std::lock_guard lock(mutex_);
        if (eos_.at(EosEvfMode) != 1) return {EosNotReady, {}, {}};
        request.viewpoint = spec_.viewpoint;
        request.exposure = exposure();
        request.sequence = ++liveFrames_;
      }
      request.light = light_ ? light_() : LightWeights{};
      request.liveView = true;
      const std::string jpeg = renderer_(request);
      Writer w;
      w.u32(static_cast<std::uint32_t>(8 + jpeg.size())).u32(1).bytes(jpeg);
      return {Ok, {}, w.take()};
    }
    default:
      handled = false;
      return {};
  }
}

EmulatedCamera::Reply EmulatedCamera::standard(const Operation& op) {
  auto param = [&](std::size_t i) { return i < op.params.size() ? op.params[i] : 0u; };
  std::unique_lock lock(mutex_);
  if (op.code != GetDeviceInfo && op.code != OpenSession && !sessionOpen_)
    return {SessionNotOpen, {}, {}};
  switch (op.code) {
    case GetDeviceInfo:
      return {Ok, {}, deviceInfo()};
    case OpenSession:
      if (sessionOpen_) return {SessionAlreadyOpen, {}, {}};
      sessionOpen_ = true;
      return {};
    case CloseSession:
      sessionOpen_ = false;
      return {};
    case GetStorageIDs:
      return {Ok, {}, Writer().array32({kStorage}).take()};
    case GetStorageInfo:
      if (param(0) != kStorage) return {InvalidStorageId, {}, {}};
      return {Ok, {}, storageInfo()};
    case GetNumObjects:
    case GetObjectHandles: {
      // Parent 0xFFFFFFFF: the root level; 0: every object; else an association's children.
      const std::uint32_t parent = param(2);
      std::vector<std::uint32_t> handles;
      for (const auto& [h, o] : objects_) {
        if (!o.onCard) continue;
        if (parent == 0 || (parent == 0xFFFFFFFF && o.parent == 0) || o.parent == parent)
          handles.push_back(h);
      }
      if (op.code == GetNumObjects) return {Ok, {static_cast<std::uint32_t>(handles.size())}, {}};
      return {Ok, {}, Writer().array32(handles).take()};
    }
    case GetObjectInfo: {
      auto it = objects_.find(param(0));
      if (it == objects_.end()) return {InvalidObjectHandle, {}, {}};
      return {Ok, {}, objectInfo(it->second)};
    }
    case GetObject: {
      auto it = objects_.find(param(0));
      if (it == objects_.end() || it->second.format == Association)
        return {InvalidObjectHandle, {}, {}};
      return {Ok, {}, it->second.data, true};
    }
    case GetPartialObject: {
      auto it = objects_.find(param(0));
      if (it == objects_.end() || it->second.format == Association)
        return {InvalidObjectHandle, {}, {}};
      const std::string& d = it->second.data;
      const std::size_t offset = std::min<std::size_t>(param(1), d.size());
      std::string chunk = d.substr(offset, param(2));
      const auto n = static_cast<std::uint32_t>(chunk.size());
      return {Ok, {n}, std::move(chunk), true};
    }
    case DeleteObject: {
      auto it = objects_.find(param(0));
      if (it == objects_.end() || it->second.format == Association)
        return {InvalidObjectHandle, {}, {}};
      objects_.erase(it);
      return {};
    }
    case InitiateCapture:
      if (spec_.canon) return {OperationNotSupported, {}, {}};
      if (usedBytes() >= capacity()) return {StoreFull, {}, {}};
      {
        // The light is read outside the lock (the LED emulator may hold its own).
        lock.unlock();
        const LightWeights light = light_ ? light_() : LightWeights{};
        lock.lock();
        queueShot(light);
      }
      renderWake_.notify_all();
      return {};
    case GetDevicePropDesc:
    case GetDevicePropValue: {
      if (spec_.canon) return {OperationNotSupported, {}, {}};
      auto it = properties_.find(static_cast<std::uint16_t>(param(0)));
      if (it == properties_.end()) return {DevicePropNotSupported, {}, {}};
      if (op.code == GetDevicePropDesc) return {Ok, {}, propertyDescription(it->first, it->second)};
      return {
          Ok, {}, Writer().value(static_cast<DataType>(it->second.type), it->second.value).take()};
    }
    case SetDevicePropValue: {
      if (spec_.canon) return {OperationNotSupported, {}, {}};
      auto it = properties_.find(static_cast<std::uint16_t>(param(0)));
      if (it == properties_.end()) return {DevicePropNotSupported, {}, {}};
      Property& p = it->second;
      if (!p.settable) return {0x200E /* AccessDenied */, {}, {}};
      Reader in(op.dataIn, "SetDevicePropValue data");
      const std::uint32_t value = in.value(static_cast<DataType>(p.type));
      bool valid = p.values.empty() ? value >= p.min && value <= p.max : false;
      for (auto v : p.values) valid = valid || v == value;
      if (!valid) return {InvalidDevicePropValue, {}, {}};
      p.value = value;
      return {};
    }
    case GetStreamInfo: {
      // PTP 1.1 stream info, 36 bytes: the video stream that libgphoto2 previews through.
      Writer w;
      w.u64(36).u64(1000000).u32(0).u32(1u << 20).u32(0).u32(1u << 20).u32(0);
      return {Ok, {}, w.take()};
    }
    case GetStream: {
      ShotRequest request;
      request.viewpoint = spec_.viewpoint;
      request.exposure = exposure();
      request.liveView = true;
      request.sequence = ++liveFrames_;
      lock.unlock();
      request.light = light_ ? light_() : LightWeights{};
      std::string jpeg = renderer_(request);
      lock.lock();
      return {Ok, {}, std::move(jpeg)};
    }
    default:
      return {OperationNotSupported, {}, {}};
  }
}

}  // namespace skin::camera
