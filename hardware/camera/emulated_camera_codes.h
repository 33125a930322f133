#pragma once
// The PTP and Canon EOS codes and records of the camera emulator (internal to
// hardware/camera): PTP 1.1 (ISO 15740) device properties, the EOS properties libgphoto2's ptp2
// driver reads, and the packing of EOS image formats and event records.
#include <cstdint>
#include <string>
#include <string_view>

#include "hardware/camera/ptp.h"

namespace skin::camera::emulator_codes {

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
inline std::string eosImageFormatPayload(std::uint32_t code) {
  Writer w;
  const bool raw = (code & 0x0800) != 0, jpeg = code == kEosJpegLargeFine || code == kEosRawJpeg;
  w.u32((raw ? 1u : 0u) + (jpeg ? 1u : 0u));
  if (raw) w.u32(0x10).u32(6).u32(0).u32(4);
  if (jpeg) w.u32(0x10).u32(1).u32(0).u32(3);
  return w.take();
}
inline std::uint32_t eosImageFormatCode(Reader& in) {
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

inline std::string record(std::uint32_t type, std::string_view payload) {
  Writer w;
  w.u32(static_cast<std::uint32_t>(8 + payload.size())).u32(type).bytes(payload);
  return w.take();
}

inline std::string nulTerminated(const std::string& s) {
  return s + std::string(1, '\0');
}

}  // namespace skin::camera::emulator_codes
