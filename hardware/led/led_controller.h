#pragma once
// Host side of the LED sphere controller (protocol v1): requests with ids, per-request timeouts,
// retries with backoff for idempotent commands, reconnect after an unplug with the presets,
// gains and watchdog re-sent, and events delivered as Qt signals and to blocking waiters.
// The blocking calls serve the CLI and worker threads; a GUI keeps the object in a worker thread.
#include <QObject>
#include <QString>
#include <QVariantMap>
#include <deque>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hardware/led/protocol.h"
#include "hardware/led/transport.h"

class QTimer;

namespace skin::led {

// The USB identity the controller firmware enumerates with (docs/led-protocol.md).
inline constexpr quint16 kUsbVendorId = 0x16c0;
inline constexpr quint16 kUsbProductId = 0x27dd;

struct PortInfo {
  std::string path, description, serialNumber, manufacturer;
  int vendorId = -1, productId = -1;  // -1: not a USB device
  bool controller = false;            // enumerates with the controller's VID:PID
};
// The serial ports the system enumerates. Pseudo-terminals (the emulator) are not among them:
// open those by path.
std::vector<PortInfo> listPorts();
// "serial:SN" → the enumerated port with that USB serial number; anything else is a path or a
// port name and is returned as it is.
std::string resolvePort(const std::string& port);

struct LedState {
  bool connected = false;
  std::string preset;  // "0".."15" or "none"
  std::array<unsigned, kChannelCount> levels{};
  std::vector<double> temperatures;
  double supplyV = 0;
  unsigned faults = 0;
  bool running = false;
  double blueDose = 0, blueLimit = 0;
  int watchdogMs = 0;
  nlohmann::json toJson() const;
};

class LedController : public QObject {
  Q_OBJECT

 public:
  struct Options {
    int timeoutMs = 500;  // per attempt
    int retries = 3;      // extra attempts for idempotent requests, and reopen attempts
    int backoffMs = 50;   // doubled after each failed attempt
  };

  explicit LedController(QObject* parent = nullptr);
  LedController(Options options, QObject* parent = nullptr);
  ~LedController() override;

  // Opens the port (a path such as /dev/ttyACM0 or /dev/pts/3, a port name, serial:SN for a USB
  // serial number, or usb / usb:VID:PID for the vendor-class transport),
  // checks HELLO's protocol version. Throws skin::Error naming the port.
  void open(const std::string& port);
  void close();
  bool isOpen() const;
  void setOptions(const Options& options);  // throws for values out of range
  const std::string& port() const { return port_; }
  const Fields& identity() const { return hello_; }  // HELLO's fields

  // One request ("STATUS", "PRESET RECALL 1"); returns the OK reply. A device error throws
  // ProtocolError with its code; no reply (after the retries) or a lost port throws skin::Error.
  // Only idempotent requests are resent; RUN is not.
  Message request(const std::string& commandLine, bool idempotent = true);

  LedState status();
  void setLevels(const std::map<std::string, unsigned>& levels);
  void setWeights(const std::map<std::string, double>& weights);  // through the channel gains
  void setGains(const std::map<std::string, double>& gains);
  // Stored presets; remembered here and re-sent after a reconnect.
  void definePreset(int n, const std::map<std::string, double>& weights);
  void recallPreset(int n);
  void off();
  void setWatchdog(int ms);
  void defineSequence(const std::vector<std::string>& steps);
  Fields run();  // starts the sequence; its events follow
  // Waits for the event `name` (reading and queueing others); nullopt on timeout.
  std::optional<Message> waitForEvent(const std::string& name, int timeoutMs);
  // The first of several events (e.g. DONE or ABORTED) to arrive.
  std::optional<Message> waitForEvent(const std::vector<std::string>& names, int timeoutMs);
  std::vector<Message> takeEvents();  // the events received so far, oldest first
  // A PING every `intervalMs` from a timer in this object's thread (0 stops): keeps the
  // controller's watchdog from switching the lights off while the host is alive.
  void startHeartbeat(int intervalMs);
  int reconnects() const { return reconnects_; }
  int ignoredLines() const { return ignoredLines_; }
  int attempts() const { return attempts_; }  // requests written, resends included

 signals:
  void eventReceived(const QString& name, const QVariantMap& fields);
  void connectionChanged(bool connected);
  void stateChanged();
  void usbHotplug(bool arrived);  // the vendor-class device arrived or left

 private:
  void openPort();
  void reconnect(const std::string& why);
  void resync();
  // Reads until a complete line or the deadline; false on timeout. Throws on a lost port.
  bool readLine(std::string& line, int timeoutMs);
  void backoff(int attempt) const;
  void dispatch(const Message& event);

  Options options_;
  std::string port_;
  std::unique_ptr<Transport> transport_;
  QTimer* heartbeat_ = nullptr;  // a child of this object
  int heartbeatMs_ = 0;
  std::string buffer_;
  std::deque<Message> events_;
  Fields hello_;
  std::map<int, std::string> presets_;   // n → "PRESET MIX n ..." as sent
  std::map<std::string, double> gains_;  // every gain this host set, re-sent after a reconnect
  int watchdogMs_ = 0;
  std::uint32_t nextId_ = 1;
  int reconnects_ = 0;
  int ignoredLines_ = 0;
  int attempts_ = 0;
  bool resyncing_ = false;
};

}  // namespace skin::led
