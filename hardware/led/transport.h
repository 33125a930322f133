#pragma once
// Byte transports under the LED controller's line protocol: USB CDC serial (Qt SerialPort, and
// pseudo-terminals by path) and USB vendor class (libusb bulk endpoints). Both block with a
// timeout; a lost device throws TransportLost so the controller can reconnect.
#include <functional>
#include <memory>
#include <string>

#include "core/util/error.h"

namespace skin::led {

class TransportLost : public Error {
 public:
  using Error::Error;
};

class Transport {
 public:
  virtual ~Transport() = default;
  // Opens (or reopens) the device; throws skin::Error naming it.
  virtual void open() = 0;
  virtual void close() = 0;
  virtual bool isOpen() const = 0;
  // Writes all bytes; throws TransportLost, or skin::Error on a timeout.
  virtual void write(const std::string& bytes, int timeoutMs) = 0;
  // The bytes that arrive within timeoutMs ("" on a timeout); throws TransportLost.
  virtual std::string read(int timeoutMs) = 0;
  virtual std::string name() const = 0;  // for messages: the path or "usb:16c0:05dc"
};

// "usb" or "usb:VID:PID" (hex): the vendor-class transport; anything else names a serial port
// (a path, a port name, or serial:SN for a USB serial number). `hotplug`, if given, hears the
// vendor-class device arrive (true) and leave (false), from the USB event thread.
std::unique_ptr<Transport> makeTransport(const std::string& port,
                                         std::function<void(bool)> hotplug = {});

}  // namespace skin::led
