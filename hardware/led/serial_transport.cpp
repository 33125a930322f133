#include "hardware/led/serial_transport.h"

#include <poll.h>

#include <QSerialPort>

#include "hardware/led/led_controller.h"

namespace skin::led {

SerialTransport::SerialTransport(std::string path) : path_(std::move(path)) {}
SerialTransport::~SerialTransport() = default;

void SerialTransport::open() {
  port_ = std::make_unique<QSerialPort>();
  // serial:SN is looked up on every open: a replugged device may come back as another ttyACM.
  port_->setPortName(QString::fromStdString(resolvePort(path_)));
  port_->setBaudRate(QSerialPort::Baud115200);  // ignored by USB CDC, needed by UARTs
  if (!port_->open(QIODevice::ReadWrite)) {
    const std::string why = port_->errorString().toStdString();
    port_.reset();
    fail("LED controller: cannot open ", path_, ": ", why);
  }
  // DTR tells a CDC device that a host is present; a pseudo-terminal refuses it, harmlessly.
  port_->setDataTerminalReady(true);
  port_->clearError();
}

void SerialTransport::close() {
  port_.reset();
}

bool SerialTransport::isOpen() const {
  return port_ && port_->isOpen();
}

bool SerialTransport::hungUp() const {
  // An unplugged CDC device (and a closed pseudo-terminal master) hangs the tty up; Qt reports
  // that only as a timeout, so ask the descriptor.
  pollfd p{static_cast<int>(port_->handle()), POLLIN, 0};
  return ::poll(&p, 1, 0) > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL));
}

void SerialTransport::write(const std::string& bytes, int timeoutMs) {
  if (!isOpen()) throw TransportLost("port closed");
  if (port_->write(bytes.data(), static_cast<qint64>(bytes.size())) !=
          static_cast<qint64>(bytes.size()) ||
      !port_->waitForBytesWritten(timeoutMs)) {
    if (port_->error() == QSerialPort::ResourceError || hungUp())
      throw TransportLost(port_->errorString().toStdString());
    port_->clear(QSerialPort::Output);  // never send this request later, after giving up on it
    fail("LED controller on ", path_, ": write timed out");
  }
}

std::string SerialTransport::read(int timeoutMs) {
  if (!isOpen()) throw TransportLost("port closed");
  if (port_->bytesAvailable() > 0 || port_->waitForReadyRead(timeoutMs))
    return port_->readAll().toStdString();
  const auto error = port_->error();
  if (error == QSerialPort::ResourceError || error == QSerialPort::PermissionError ||
      error == QSerialPort::DeviceNotFoundError)
    throw TransportLost(port_->errorString().toStdString());
  port_->clearError();  // a timeout
  if (hungUp()) throw TransportLost("the device hung up");
  return {};
}

}  // namespace skin::led
