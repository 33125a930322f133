#include "hardware/led/led_controller.h"

#include <algorithm>
#include <charconv>

#include <QDeadlineTimer>
#include <QMetaObject>
#include <QSerialPortInfo>
#include <QThread>
#include <QTimer>

namespace skin::led {

namespace {

std::string weightText(double w) {
  return fixedPoint(w, 6);
}

double fieldNumber(const Fields& f, const std::string& key) {
  const auto it = f.find(key);
  if (it == f.end()) fail("LED controller: STATUS reply has no '", key, "'");
  return parseDecimal(it->second, -1e9, 1e18, key);
}

}  // namespace

std::vector<PortInfo> listPorts() {
  std::vector<PortInfo> out;
  for (const QSerialPortInfo& i : QSerialPortInfo::availablePorts()) {
    PortInfo p;
    p.path = i.systemLocation().toStdString();
    p.description = i.description().toStdString();
    p.serialNumber = i.serialNumber().toStdString();
    p.manufacturer = i.manufacturer().toStdString();
    if (i.hasVendorIdentifier()) p.vendorId = i.vendorIdentifier();
    if (i.hasProductIdentifier()) p.productId = i.productIdentifier();
    p.controller = p.vendorId == kUsbVendorId && p.productId == kUsbProductId;
    out.push_back(std::move(p));
  }
  return out;
}

std::string resolvePort(const std::string& port) {
  if (port.rfind("serial:", 0) != 0) return port;
  const std::string serial = port.substr(7);
  for (const PortInfo& p : listPorts())
    if (p.serialNumber == serial) return p.path;
  fail("no serial port with USB serial number '", serial, "' (skinstudio led list shows them)");
}

nlohmann::json LedState::toJson() const {
  nlohmann::json levelsJson = nlohmann::json::object();
  for (std::size_t c = 0; c < kChannelCount; ++c) levelsJson[kChannels[c]] = levels[c];
  return {
      {"connected", connected},         {"preset", preset},         {"levels", levelsJson},
      {"temperatures_c", temperatures}, {"supply_v", supplyV},      {"faults", faultNames(faults)},
      {"fault_flags", faults},          {"running", running},       {"blue_dose", blueDose},
      {"blue_limit", blueLimit},        {"watchdog_ms", watchdogMs}};
}

namespace {

template <class Map, class Format>
std::string pairs(const Map& values, Format format) {
  std::string s;
  for (const auto& [name, v] : values) {
    if (channelIndex(name) < 0) fail("LED controller: no channel '", name, "'");
    s += " " + name + "=" + format(v);
  }
  return s;
}

}  // namespace

LedController::LedController(QObject* parent) : LedController(Options{}, parent) {}

LedController::LedController(Options options, QObject* parent) : QObject(parent) {
  setOptions(options);
}

void LedController::setOptions(const Options& options) {
  if (options.timeoutMs < 1 || options.timeoutMs > 600000)
    fail("LED controller: timeout ", options.timeoutMs, " ms is outside 1..600000");
  if (options.retries < 0 || options.retries > 20)
    fail("LED controller: ", options.retries, " retries is outside 0..20");
  if (options.backoffMs < 0 || options.backoffMs > 10000)
    fail("LED controller: backoff ", options.backoffMs, " ms is outside 0..10000");
  options_ = options;
}

void LedController::backoff(int attempt) const {
  // Doubling, capped at 5 s.
  const std::int64_t ms =
      std::min<std::int64_t>(5000, std::int64_t{options_.backoffMs} << std::min(attempt, 16));
  QThread::msleep(static_cast<unsigned long>(ms));
}

LedController::~LedController() = default;

bool LedController::isOpen() const {
  return transport_ && transport_->isOpen();
}

void LedController::openPort() {
  transport_->open();
  buffer_.clear();
}

void LedController::open(const std::string& port) {
  close();
  // A new device: nothing configured on the last one carries over.
  presets_.clear();
  gains_.clear();
  watchdogMs_ = 0;
  events_.clear();
  hello_.clear();
  buffer_.clear();
  port_ = port;  // serial:SN is looked up again on every (re)open
  transport_ = makeTransport(port_, [this](bool arrived) {
    // From the USB event thread: queued into this object's thread.
    QMetaObject::invokeMethod(
        this, [this, arrived] { emit usbHotplug(arrived); }, Qt::QueuedConnection);
  });
  Message hello;
  try {
    openPort();
    hello = request("HELLO");
  } catch (const Error&) {
    close();
    throw;
  }
  const auto proto = hello.fields.find("proto");
  if (proto == hello.fields.end() || proto->second != std::to_string(kProtocolVersion)) {
    const std::string got = proto == hello.fields.end() ? "none" : proto->second;
    close();
    fail("LED controller on ", port, " speaks protocol ", got, "; skinstudio needs ",
         kProtocolVersion);
  }
  hello_ = hello.fields;
  if (heartbeatMs_ > 0) startHeartbeat(heartbeatMs_);
  emit connectionChanged(true);
}

void LedController::close() {
  if (heartbeat_) heartbeat_->stop();
  const bool was = isOpen();
  transport_.reset();
  if (was) emit connectionChanged(false);
}

void LedController::reconnect(const std::string& why) {
  transport_->close();
  emit connectionChanged(false);
  std::string last = why;
  for (int attempt = 0; attempt <= options_.retries; ++attempt) {
    backoff(attempt);
    try {
      openPort();
      ++reconnects_;
      resync();
      emit connectionChanged(true);
      return;
    } catch (const ProtocolError&) {
      throw;  // the device is there and said no: not a lost device
    } catch (const Error& e) {
      last = e.what();
      transport_->close();
    }
  }
  fail("LED controller on ", port_, " was lost (", why, ") and did not come back: ", last);
}

void LedController::resync() {
  // The controller may have rebooted: restore what this host told it. A loss during the resync
  // goes back to reconnect()'s loop rather than into a nested reconnect.
  resyncing_ = true;
  struct Reset {
    bool& flag;
    ~Reset() { flag = false; }
  } reset{resyncing_};
  const Message hello = request("HELLO");
  hello_ = hello.fields;
  if (hello_.count("proto") == 0 || hello_.at("proto") != std::to_string(kProtocolVersion))
    throw Error(concat("the device now speaks protocol ",
                       hello_.count("proto") ? hello_.at("proto") : "none"));
  if (!gains_.empty()) request("GAIN" + pairs(gains_, weightText));
  for (const auto& [n, line] : presets_) request(line);
  if (watchdogMs_ > 0) request("WATCHDOG " + std::to_string(watchdogMs_));
}

bool LedController::readLine(std::string& line, int timeoutMs) {
  QDeadlineTimer deadline(timeoutMs);
  for (;;) {
    const std::size_t lf = buffer_.find('\n');
    if (lf != std::string::npos) {
      line = buffer_.substr(0, lf);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      buffer_.erase(0, lf + 1);
      return true;
    }
    if (buffer_.size() > 4 * kMaxLineBytes) buffer_.clear();  // a stream with no line breaks
    if (!isOpen()) throw TransportLost("port closed");
    const qint64 remaining = deadline.remainingTime();
    if (remaining <= 0) return false;
    buffer_ += transport_->read(static_cast<int>(remaining));
  }
}

void LedController::dispatch(const Message& event) {
  events_.push_back(event);
  if (events_.size() > 4096) events_.pop_front();
  QVariantMap fields;
  for (const auto& [k, v] : event.fields)
    fields.insert(QString::fromStdString(k), QString::fromStdString(v));
  emit eventReceived(QString::fromStdString(event.name), fields);
  if (event.name == "FAULT" || event.name == "WATCHDOG" || event.name == "DONE" ||
      event.name == "ABORTED")
    emit stateChanged();
}

Message LedController::request(const std::string& commandLine, bool idempotent) {
  if (!transport_) fail("LED controller: no port is open");
  const int attempts = idempotent ? options_.retries + 1 : 1;
  // A late reply to an earlier attempt of this same request answers it as well as a reply to the
  // latest one does (only idempotent requests are resent).
  std::vector<std::uint32_t> ids;
  int reconnectsHere = 0;
  for (int attempt = 0; attempt < attempts; ++attempt) {
    if (!isOpen()) {
      if (resyncing_) throw TransportLost("port closed");
      reconnect("port closed");
    }
    const std::uint32_t id = nextId_++;
    ids.push_back(id);
    ++attempts_;
    const std::string out = formatRequest(id, commandLine);
    bool lost = false;
    std::string lostWhy;
    try {
      transport_->write(out, options_.timeoutMs);
    } catch (const TransportLost& e) {
      lost = true;
      lostWhy = e.what();
    } catch (const Error&) {
      // A write timeout: end any partial line so the resend is not glued to it.
      try {
        transport_->write("\n", options_.timeoutMs);
      } catch (const Error&) {
      }
    }
    QDeadlineTimer deadline(options_.timeoutMs);
    while (!lost) {
      std::string line;
      try {
        if (!readLine(line, static_cast<int>(std::max<qint64>(0, deadline.remainingTime()))))
          break;  // this attempt timed out
      } catch (const Error& e) {
        lost = true;
        lostWhy = e.what();
        break;
      }
      Message m;
      try {
        m = parseMessage(line);
      } catch (const ProtocolError&) {
        ++ignoredLines_;  // line noise: not a reply, not an event
        continue;
      }
      if (m.kind == Message::Kind::Event) {
        dispatch(m);
        continue;
      }
      if (std::find(ids.begin(), ids.end(), m.id) == ids.end()) {
        ++ignoredLines_;  // a late reply to an earlier request
        continue;
      }
      if (m.kind == Message::Kind::Error) throw ProtocolError(m.name, m.text);
      return m;
    }
    if (lost) {
      if (resyncing_) throw TransportLost(lostWhy);
      if (!idempotent) {
        transport_->close();
        fail("LED controller on ", port_, " was lost during '", commandLine, "': ", lostWhy);
      }
      reconnect(lostWhy);
      if (++reconnectsHere <= options_.retries) --attempt;  // resend on the restored device
      continue;
    }
    if (attempt + 1 < attempts) backoff(attempt);
  }
  fail("LED controller on ", port_, ": no reply to '", commandLine, "' within ", options_.timeoutMs,
       " ms (", attempts, attempts == 1 ? " attempt)" : " attempts)");
}

LedState LedController::status() {
  const Message m = request("STATUS");
  LedState s;
  s.connected = true;
  s.preset = m.fields.count("preset") ? m.fields.at("preset") : "none";
  for (std::size_t c = 0; c < kChannelCount; ++c)
    s.levels[c] = static_cast<unsigned>(fieldNumber(m.fields, kChannels[c]));
  if (m.fields.count("temp")) {
    const std::string& t = m.fields.at("temp");
    std::size_t start = 0;
    while (start <= t.size()) {
      const std::size_t comma = std::min(t.find(',', start), t.size());
      s.temperatures.push_back(parseDecimal(t.substr(start, comma - start), -100, 1000, "temp"));
      start = comma + 1;
    }
  }
  s.supplyV = fieldNumber(m.fields, "vin");
  {
    std::string fault = m.fields.count("fault") ? m.fields.at("fault") : "0x0";
    if (fault.rfind("0x", 0) == 0) fault = fault.substr(2);
    unsigned v = 0;
    const auto [end, ec] = std::from_chars(fault.data(), fault.data() + fault.size(), v, 16);
    if (ec != std::errc() || end != fault.data() + fault.size())
      fail("LED controller: STATUS fault flags '", fault, "' are not hexadecimal");
    s.faults = v;
  }
  s.running = fieldNumber(m.fields, "running") != 0;
  s.blueDose = fieldNumber(m.fields, "blue_dose");
  s.blueLimit = fieldNumber(m.fields, "blue_limit");
  s.watchdogMs = static_cast<int>(fieldNumber(m.fields, "watchdog_ms"));
  return s;
}

void LedController::setLevels(const std::map<std::string, unsigned>& levels) {
  request("SET" + pairs(levels, [](unsigned v) { return std::to_string(v); }));
  emit stateChanged();
}

void LedController::setWeights(const std::map<std::string, double>& weights) {
  request("MIX" + pairs(weights, weightText));
  emit stateChanged();
}

void LedController::setGains(const std::map<std::string, double>& gains) {
  request("GAIN" + pairs(gains, weightText));
  for (const auto& [name, gain] : gains) gains_[name] = gain;
}

void LedController::definePreset(int n, const std::map<std::string, double>& weights) {
  const std::string line = "PRESET MIX " + std::to_string(n) + pairs(weights, weightText);
  request(line);
  presets_[n] = line;
}

void LedController::recallPreset(int n) {
  request("PRESET RECALL " + std::to_string(n));
  emit stateChanged();
}

void LedController::off() {
  request("OFF");
  emit stateChanged();
}

void LedController::setWatchdog(int ms) {
  request("WATCHDOG " + std::to_string(ms));
  watchdogMs_ = ms;
}

void LedController::defineSequence(const std::vector<std::string>& steps) {
  std::string line = "SEQ";
  for (const std::string& s : steps) line += " " + s;
  request(line);
}

Fields LedController::run() {
  const Message m = request("RUN", /*idempotent=*/false);
  emit stateChanged();
  return m.fields;
}

std::optional<Message> LedController::waitForEvent(const std::string& name, int timeoutMs) {
  return waitForEvent(std::vector<std::string>{name}, timeoutMs);
}

std::optional<Message> LedController::waitForEvent(const std::vector<std::string>& names,
                                                   int timeoutMs) {
  QDeadlineTimer deadline(timeoutMs);
  for (;;) {
    for (auto it = events_.begin(); it != events_.end(); ++it)
      if (std::find(names.begin(), names.end(), it->name) != names.end()) {
        Message m = *it;
        events_.erase(it);  // a second wait waits for the next one
        return m;
      }
    std::string line;
    const qint64 remaining = deadline.remainingTime();
    if (remaining <= 0) return std::nullopt;
    if (!readLine(line, static_cast<int>(remaining))) return std::nullopt;
    try {
      const Message m = parseMessage(line);
      if (m.kind == Message::Kind::Event)
        dispatch(m);
      else
        ++ignoredLines_;
    } catch (const ProtocolError&) {
      ++ignoredLines_;
    }
  }
}

std::vector<Message> LedController::takeEvents() {
  std::vector<Message> out(events_.begin(), events_.end());
  events_.clear();
  return out;
}

void LedController::startHeartbeat(int intervalMs) {
  heartbeatMs_ = std::max(0, intervalMs);
  if (intervalMs <= 0) {
    if (heartbeat_) heartbeat_->stop();
    return;
  }
  if (!heartbeat_) {
    heartbeat_ = new QTimer(this);  // a child: it follows this object's thread
    QObject::connect(heartbeat_, &QTimer::timeout, this, [this] {
      try {
        request("PING");
      } catch (const Error&) {
        emit connectionChanged(isOpen());
      }
    });
  }
  heartbeat_->start(intervalMs);
}

}  // namespace skin::led
