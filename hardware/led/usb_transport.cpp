#include "hardware/led/usb_transport.h"

#include <libusb-1.0/libusb.h>

#include <cstdio>

namespace skin::led {

namespace {

int LIBUSB_CALL hotplugTrampoline(libusb_context*, libusb_device*, libusb_hotplug_event event,
                                  void* self) {
  static_cast<UsbTransport*>(self)->onHotplug(event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED);
  return 0;  // stay registered
}

bool lostDevice(int r) {
  return r == LIBUSB_ERROR_NO_DEVICE || r == LIBUSB_ERROR_IO;
}

}  // namespace

UsbTransport::UsbTransport(unsigned vendorId, unsigned productId, std::function<void(bool)> hotplug)
    : vendorId_(vendorId), productId_(productId), hotplug_(std::move(hotplug)) {
  if (const int r = libusb_init(&context_); r != 0)
    fail("LED controller: libusb initialisation failed: ", libusb_error_name(r));
  if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
    libusb_hotplug_callback_handle h = 0;
    if (libusb_hotplug_register_callback(
            context_,
            static_cast<libusb_hotplug_event>(LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED |
                                              LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT),
            static_cast<libusb_hotplug_flag>(0), static_cast<int>(vendorId_),
            static_cast<int>(productId_), LIBUSB_HOTPLUG_MATCH_ANY, hotplugTrampoline, this,
            &h) == LIBUSB_SUCCESS) {
      hotplugHandle_ = h;
      hotplugRegistered_ = true;
    }
  }
  // The dedicated event thread: hotplug callbacks run here, never in a caller's thread.
  events_ = std::thread([this] {
    while (!stop_.load()) {
      timeval tv{0, 50000};
      libusb_handle_events_timeout_completed(context_, &tv, nullptr);
    }
  });
}

UsbTransport::~UsbTransport() {
  close();
  stop_ = true;
  if (hotplugRegistered_) libusb_hotplug_deregister_callback(context_, hotplugHandle_);
  libusb_interrupt_event_handler(context_);
  events_.join();
  libusb_exit(context_);
}

std::string UsbTransport::name() const {
  char b[32];
  std::snprintf(b, sizeof b, "usb:%04x:%04x", vendorId_, productId_);
  return b;
}

void UsbTransport::onHotplug(bool arrived) {
  if (!arrived) left_ = true;
  if (hotplug_) hotplug_(arrived);
}

void UsbTransport::open() {
  close();
  handle_ = libusb_open_device_with_vid_pid(context_, static_cast<std::uint16_t>(vendorId_),
                                            static_cast<std::uint16_t>(productId_));
  if (!handle_)
    fail("LED controller: no USB device ", name(),
         " (is it plugged in, and may this user open it?)");
  libusb_set_auto_detach_kernel_driver(handle_, 1);
  if (const int r = libusb_claim_interface(handle_, 0); r != 0) {
    libusb_close(handle_);
    handle_ = nullptr;
    fail("LED controller: cannot claim interface 0 of ", name(), ": ", libusb_error_name(r));
  }
  left_ = false;
}

void UsbTransport::close() {
  if (!handle_) return;
  libusb_release_interface(handle_, 0);
  libusb_close(handle_);
  handle_ = nullptr;
}

bool UsbTransport::isOpen() const {
  return handle_ != nullptr;
}

void UsbTransport::write(const std::string& bytes, int timeoutMs) {
  if (!handle_ || left_) throw TransportLost(name() + " was unplugged");
  std::string data = bytes;
  int sent = 0;
  const int r =
      libusb_bulk_transfer(handle_, kBulkOut, reinterpret_cast<unsigned char*>(data.data()),
                           static_cast<int>(data.size()), &sent, static_cast<unsigned>(timeoutMs));
  if (lostDevice(r)) throw TransportLost(concat(name(), ": ", libusb_error_name(r)));
  if (r != 0 || sent != static_cast<int>(data.size()))
    fail("LED controller on ", name(), ": bulk OUT failed: ", libusb_error_name(r));
}

std::string UsbTransport::read(int timeoutMs) {
  if (!handle_ || left_) throw TransportLost(name() + " was unplugged");
  unsigned char buffer[512];
  int got = 0;
  const int r = libusb_bulk_transfer(handle_, kBulkIn, buffer, sizeof buffer, &got,
                                     static_cast<unsigned>(std::max(1, timeoutMs)));
  if (r == LIBUSB_ERROR_TIMEOUT)  // what arrived before the timeout still counts
    return std::string(reinterpret_cast<const char*>(buffer), static_cast<std::size_t>(got));
  if (lostDevice(r) || left_) throw TransportLost(concat(name(), ": ", libusb_error_name(r)));
  if (r != 0) fail("LED controller on ", name(), ": bulk IN failed: ", libusb_error_name(r));
  return std::string(reinterpret_cast<const char*>(buffer), static_cast<std::size_t>(got));
}

}  // namespace skin::led
