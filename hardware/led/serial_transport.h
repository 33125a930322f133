#pragma once
// USB CDC-ACM (or any serial port, or a pseudo-terminal) through Qt SerialPort.
#include <memory>

#include "hardware/led/transport.h"

class QSerialPort;

namespace skin::led {

class SerialTransport final : public Transport {
 public:
  explicit SerialTransport(std::string path);
  ~SerialTransport() override;
  void open() override;
  void close() override;
  bool isOpen() const override;
  void write(const std::string& bytes, int timeoutMs) override;
  std::string read(int timeoutMs) override;
  std::string name() const override { return path_; }

 private:
  bool hungUp() const;
  std::string path_;
  std::unique_ptr<QSerialPort> port_;
};

}  // namespace skin::led
