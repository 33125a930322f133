#include "hardware/led/transport.h"

#include <charconv>

#include "hardware/led/serial_transport.h"
#include "hardware/led/usb_transport.h"

namespace skin::led {

namespace {

unsigned hexId(std::string_view text, std::string_view port) {
  unsigned v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v, 16);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty() || v > 0xffff)
    fail("port '", port, "': expected usb or usb:VID:PID with hexadecimal ids");
  return v;
}

}  // namespace

std::unique_ptr<Transport> makeTransport(const std::string& port,
                                         std::function<void(bool)> hotplug) {
  if (port == "usb")
    return std::make_unique<UsbTransport>(kUsbVendorClassVendorId, kUsbVendorClassProductId,
                                          std::move(hotplug));
  if (port.rfind("usb:", 0) == 0) {
    const std::string_view rest = std::string_view(port).substr(4);
    const std::size_t colon = rest.find(':');
    if (colon == std::string_view::npos)
      fail("port '", port, "': expected usb or usb:VID:PID with hexadecimal ids");
    return std::make_unique<UsbTransport>(hexId(rest.substr(0, colon), port),
                                          hexId(rest.substr(colon + 1), port), std::move(hotplug));
  }
  return std::make_unique<SerialTransport>(port);
}

}  // namespace skin::led
