#include "hardware/camera/ptp.h"

#include <cstdio>

#include "core/util/error.h"

namespace skin::camera::ptp {

Writer& Writer::u8(std::uint8_t v) {
  data_.push_back(static_cast<char>(v));
  return *this;
}
Writer& Writer::u16(std::uint16_t v) {
  for (int i = 0; i < 2; ++i) data_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return *this;
}
Writer& Writer::u32(std::uint32_t v) {
  for (int i = 0; i < 4; ++i) data_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return *this;
}
Writer& Writer::u64(std::uint64_t v) {
  for (int i = 0; i < 8; ++i) data_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return *this;
}
Writer& Writer::value(DataType type, std::uint32_t v) {
  switch (type) {
    case UInt8:
      return u8(static_cast<std::uint8_t>(v));
    case UInt16:
      return u16(static_cast<std::uint16_t>(v));
    case UInt32:
      return u32(v);
  }
  fail("PTP: unknown data type ", static_cast<int>(type));
}
Writer& Writer::str(std::string_view ascii) {
  if (ascii.empty()) return u8(0);
  if (ascii.size() > 254) fail("PTP: string longer than 254 characters: ", ascii.substr(0, 40));
  u8(static_cast<std::uint8_t>(ascii.size() + 1));
  for (char c : ascii) u16(static_cast<unsigned char>(c));
  return u16(0);
}
Writer& Writer::array16(const std::vector<std::uint16_t>& values) {
  u32(static_cast<std::uint32_t>(values.size()));
  for (auto v : values) u16(v);
  return *this;
}
Writer& Writer::array32(const std::vector<std::uint32_t>& values) {
  u32(static_cast<std::uint32_t>(values.size()));
  for (auto v : values) u32(v);
  return *this;
}
Writer& Writer::bytes(std::string_view raw) {
  data_.append(raw);
  return *this;
}

std::uint64_t Reader::take(int bytes) {
  if (remaining() < static_cast<std::size_t>(bytes))
    fail(what_, ": truncated (", bytes, " more bytes needed at offset ", at_, ")");
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(data_[at_ + i])) << (8 * i);
  at_ += static_cast<std::size_t>(bytes);
  return v;
}
std::uint8_t Reader::u8() {
  return static_cast<std::uint8_t>(take(1));
}
std::uint16_t Reader::u16() {
  return static_cast<std::uint16_t>(take(2));
}
std::uint32_t Reader::u32() {
  return static_cast<std::uint32_t>(take(4));
}
std::uint64_t Reader::u64() {
  return take(8);
}
std::uint32_t Reader::value(DataType type) {
  switch (type) {
    case UInt8:
      return u8();
    case UInt16:
      return u16();
    case UInt32:
      return u32();
  }
  fail(what_, ": unknown data type ", static_cast<int>(type));
}

std::string operationName(std::uint16_t code) {
  switch (code) {
    case GetDeviceInfo:
      return "GetDeviceInfo";
    case OpenSession:
      return "OpenSession";
    case CloseSession:
      return "CloseSession";
    case GetStorageIDs:
      return "GetStorageIDs";
    case GetStorageInfo:
      return "GetStorageInfo";
    case GetNumObjects:
      return "GetNumObjects";
    case GetObjectHandles:
      return "GetObjectHandles";
    case GetObjectInfo:
      return "GetObjectInfo";
    case GetObject:
      return "GetObject";
    case DeleteObject:
      return "DeleteObject";
    case InitiateCapture:
      return "InitiateCapture";
    case GetDevicePropDesc:
      return "GetDevicePropDesc";
    case GetDevicePropValue:
      return "GetDevicePropValue";
    case SetDevicePropValue:
      return "SetDevicePropValue";
    case GetPartialObject:
      return "GetPartialObject";
    case GetStreamInfo:
      return "GetStreamInfo";
    case GetStream:
      return "GetStream";
    case EosGetStorageIDs:
      return "EOS GetStorageIDs";
    case EosGetStorageInfo:
      return "EOS GetStorageInfo";
    case EosSetDevicePropValueEx:
      return "EOS SetDevicePropValueEx";
    case EosSetRemoteMode:
      return "EOS SetRemoteMode";
    case EosSetEventMode:
      return "EOS SetEventMode";
    case EosGetEvent:
      return "EOS GetEvent";
    case EosTransferComplete:
      return "EOS TransferComplete";
    case EosPcHddCapacity:
      return "EOS PCHDDCapacity";
    case EosSetUiLock:
      return "EOS SetUILock";
    case EosResetUiLock:
      return "EOS ResetUILock";
    case EosRemoteReleaseOn:
      return "EOS RemoteReleaseOn";
    case EosRemoteReleaseOff:
      return "EOS RemoteReleaseOff";
    case EosGetViewFinderData:
      return "EOS GetViewFinderData";
    default:
      break;
  }
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%04X", code);
  return hex;
}

}  // namespace skin::camera::ptp
