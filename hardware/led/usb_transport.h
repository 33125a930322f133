#pragma once
// USB vendor-class transport through libusb-1.0: the same line protocol over bulk endpoints
// (OUT 0x01, IN 0x81, interface 0), a dedicated event thread for hotplug arrive/leave, and a
// device that leaves mid-transfer reported as TransportLost.
#include <atomic>
#include <functional>
#include <mutex>
#include <thread>

#include "hardware/led/transport.h"

struct libusb_context;
struct libusb_device_handle;

namespace skin::led {

// The vendor-class identity (docs/led-protocol.md): the shared V-USB vendor-class VID:PID.
inline constexpr unsigned kUsbVendorClassVendorId = 0x16c0;
inline constexpr unsigned kUsbVendorClassProductId = 0x05dc;
inline constexpr unsigned char kBulkOut = 0x01, kBulkIn = 0x81;

class UsbTransport final : public Transport {
 public:
  UsbTransport(unsigned vendorId, unsigned productId, std::function<void(bool)> hotplug = {});
  ~UsbTransport() override;
  void open() override;
  void close() override;
  bool isOpen() const override;
  void write(const std::string& bytes, int timeoutMs) override;
  std::string read(int timeoutMs) override;
  std::string name() const override;

  // libusb's hotplug callback (C linkage trampoline in the .cpp).
  void onHotplug(bool arrived);

 private:
  unsigned vendorId_, productId_;
  std::function<void(bool)> hotplug_;
  libusb_context* context_ = nullptr;
  libusb_device_handle* handle_ = nullptr;
  int hotplugHandle_ = 0;
  bool hotplugRegistered_ = false;
  std::atomic<bool> left_{false};  // the open device was unplugged
  std::atomic<bool> stop_{false};
  std::thread events_;
};

}  // namespace skin::led
