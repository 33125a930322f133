#pragma once
// PTP (ISO 15740) and its PTP/IP transport, as much as skinstudio's camera emulator speaks:
// operation, response and event codes, Canon EOS vendor codes, and little-endian dataset
// packing (docs/hardware.md §2; the byte layouts libgphoto2's ptp2 camlib reads). Plain C++.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace skin::camera::ptp {

// Operations.
enum Op : std::uint16_t {
  GetDeviceInfo = 0x1001,
  OpenSession = 0x1002,
  CloseSession = 0x1003,
  GetStorageIDs = 0x1004,
  GetStorageInfo = 0x1005,
  GetNumObjects = 0x1006,
  GetObjectHandles = 0x1007,
  GetObjectInfo = 0x1008,
  GetObject = 0x1009,
  DeleteObject = 0x100B,
  InitiateCapture = 0x100E,
  GetDevicePropDesc = 0x1014,
  GetDevicePropValue = 0x1015,
  SetDevicePropValue = 0x1016,
  GetPartialObject = 0x101B,
  GetStreamInfo = 0x1024,
  GetStream = 0x1025,
  // Canon EOS
  EosGetStorageIDs = 0x9101,
  EosGetStorageInfo = 0x9102,
  EosSetDevicePropValueEx = 0x9110,
  EosSetRemoteMode = 0x9114,
  EosSetEventMode = 0x9115,
  EosGetEvent = 0x9116,
  EosTransferComplete = 0x9117,
  EosPcHddCapacity = 0x911A,
  EosSetUiLock = 0x911B,
  EosResetUiLock = 0x911C,
  EosRemoteReleaseOn = 0x9128,
  EosRemoteReleaseOff = 0x9129,
  EosGetViewFinderData = 0x9153,
};

// Responses.
enum Rc : std::uint16_t {
  Ok = 0x2001,
  GeneralError = 0x2002,
  SessionNotOpen = 0x2003,
  OperationNotSupported = 0x2005,
  StoreFull = 0x200C,
  InvalidStorageId = 0x2008,
  InvalidObjectHandle = 0x2009,
  DevicePropNotSupported = 0x200A,
  DeviceBusy = 0x2019,
  InvalidDevicePropValue = 0x201C,
  SessionAlreadyOpen = 0x201E,
  EosNotReady = 0xA102,
};

// Events.
enum Ev : std::uint16_t {
  ObjectAdded = 0x4002,
  StoreFullEvent = 0x400A,
  CaptureComplete = 0x400D,
};

// Canon EOS GetEvent record types.
enum EosRecord : std::uint32_t {
  EosObjectAddedEx = 0xC181,
  EosRequestObjectTransfer = 0xC186,
  EosPropValueChanged = 0xC189,
  EosAvailListChanged = 0xC18A,
};

// Object formats.
enum Format : std::uint16_t {
  Association = 0x3001,
  Tiff = 0x300D,
  Jpeg = 0x3801,
};

// Data types of device properties.
enum DataType : std::uint16_t { UInt8 = 0x0002, UInt16 = 0x0004, UInt32 = 0x0006 };

// PTP/IP packet types (§2.1).
enum PacketType : std::uint32_t {
  InitCommandRequest = 1,
  InitCommandAck = 2,
  InitEventRequest = 3,
  InitEventAck = 4,
  InitFail = 5,
  CommandRequest = 6,
  CommandResponse = 7,
  EventPacket = 8,
  StartData = 9,
  Data = 10,
  Cancel = 11,
  EndData = 12,
};

// Little-endian dataset writer.
class Writer {
 public:
  Writer& u8(std::uint8_t v);
  Writer& u16(std::uint16_t v);
  Writer& u32(std::uint32_t v);
  Writer& u64(std::uint64_t v);
  Writer& value(DataType type, std::uint32_t v);  // by a property's data type
  // A PTP string: u8 character count including the NUL, then UCS-2LE; "" is a single 0.
  Writer& str(std::string_view ascii);
  Writer& array16(const std::vector<std::uint16_t>& values);
  Writer& array32(const std::vector<std::uint32_t>& values);
  Writer& bytes(std::string_view raw);
  const std::string& data() const { return data_; }
  std::string take() { return std::move(data_); }

 private:
  std::string data_;
};

// Little-endian reader over a byte string; reading past the end throws skin::Error naming `what`.
class Reader {
 public:
  Reader(std::string_view data, std::string what) : data_(data), what_(std::move(what)) {}
  std::uint8_t u8();
  std::uint16_t u16();
  std::uint32_t u32();
  std::uint64_t u64();
  std::uint32_t value(DataType type);
  std::string_view rest() const { return data_.substr(at_); }
  std::size_t remaining() const { return data_.size() - at_; }

 private:
  std::uint64_t take(int bytes);
  std::string_view data_;
  std::string what_;
  std::size_t at_ = 0;
};

std::string operationName(std::uint16_t code);  // "GetObject", or "0x9999" when unknown

}  // namespace skin::camera::ptp
