#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>

#include "core/util/error.h"
#include "hardware/camera/emulated_camera.h"
#include "hardware/camera/emulated_camera_codes.h"

// The emulated camera's side of PTP: its datasets (DeviceInfo, StorageInfo, ObjectInfo,
// property descriptions) and the operations it answers, generic and Canon EOS.
namespace skin::camera {

using namespace emulator_codes;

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
