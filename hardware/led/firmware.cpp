#include "hardware/led/firmware.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>

namespace skin::led {

namespace {

std::string hex(unsigned v) {
  char b[16];
  const auto r = std::to_chars(b, b + sizeof b, v, 16);
  std::string out(b, r.ptr);
  for (char& c : out)
    if (c >= 'a' && c <= 'f') c = static_cast<char>(c - 'a' + 'A');
  return out;
}

Micros milliseconds(std::string_view text, std::string_view what) {
  return static_cast<Micros>(parseInteger(text, 0, 600000, what)) * 1000;
}

}  // namespace

void FirmwareOptions::check() const {
  if (uid.empty() || uid.find_first_of(" \t\r\n") != std::string::npos)
    fail("firmware options: uid '", uid, "' is empty or has a space (HELLO sends it as a token)");
  if (firmwareVersion.empty() || firmwareVersion.find_first_of(" \t\r\n") != std::string::npos)
    fail("firmware options: firmwareVersion '", firmwareVersion, "' is empty or has a space");
  if (!(ambientC > -50 && ambientC < 150))
    fail("firmware options: ambientC = ", ambientC, " is not in -50..150 °C");
  if (!(riseAtFullC >= 0 && riseAtFullC < 500))
    fail("firmware options: riseAtFullC = ", riseAtFullC, " is not in 0..500 °C");
  if (!(thermalTauS > 0 && thermalTauS < 1e6))
    fail("firmware options: thermalTauS = ", thermalTauS, " is not in (0, 1e6) s");
  if (!(overTemperatureC > ambientC && overTemperatureC < 500))
    fail("firmware options: overTemperatureC = ", overTemperatureC, " is not above ambientC (",
         ambientC, ") and below 500 °C");
  if (!(blueLimit > 0 && blueLimit < 1e9))
    fail("firmware options: blueLimit = ", blueLimit, " is not in (0, 1e9) s");
  if (!(blueWindowS > 0 && blueWindowS < 1e9))
    fail("firmware options: blueWindowS = ", blueWindowS, " is not in (0, 1e9) s");
  if (!(supplyV > 0 && supplyV < 1000))
    fail("firmware options: supplyV = ", supplyV, " is not in (0, 1000) V");
  for (std::size_t i = 0; i < shutterLagUs.size(); ++i)
    if (shutterLagUs[i] < 0 || shutterLagUs[i] > 10000000)
      fail("firmware options: shutterLagUs[", i, "] = ", shutterLagUs[i], " is not in 0..10 s");
}

LedFirmware::LedFirmware(FirmwareOptions options) : options_(std::move(options)) {
  options_.check();
  gain_.fill(1.0);
  temperature_.fill(options_.ambientC);
  defined_[0] = true;  // preset 0: all off, fixed
}

void LedFirmware::apply(const Levels& levels, int preset) {
  levels_ = levels;
  preset_ = preset;
}

void LedFirmware::lightsOff(Micros now, std::vector<std::string>& events, const char* why) {
  apply(Levels{}, 0);
  if (!timeline_.empty()) {
    timeline_.clear();
    events.push_back(concat("! ABORTED reason=", why, " t=", now));
  }
}

LedFirmware::Levels LedFirmware::levelsFrom(const Fields& fields, bool weights) const {
  Levels out{};
  for (const auto& [name, value] : fields) {
    const int c = channelIndex(name);
    if (c < 0) throw ProtocolError("bad-channel", concat("no channel '", name, "'"));
    const auto i = static_cast<std::size_t>(c);
    if (weights) {
      const double w = parseDecimal(value, 0.0, 1e6, name);
      const double duty = std::round(w * gain_[i] * kMaxLevel);
      if (duty > kMaxLevel)
        throw ProtocolError("bad-value", concat(name, " weight ", value, " x gain ", gain_[i],
                                                " exceeds full duty"));
      out[i] = static_cast<std::uint32_t>(duty);
    } else {
      out[i] = static_cast<std::uint32_t>(parseInteger(value, 0, kMaxLevel, name));
    }
  }
  return out;
}

void LedFirmware::requireNoFault(const Levels& next) const {
  const bool dark = std::all_of(next.begin(), next.end(), [](std::uint32_t v) { return v == 0; });
  if ((faults_ & kFaultOverTemperature) && !dark)
    throw ProtocolError("fault", "over-temperature: lights stay off until CLEAR");
  if ((faults_ & kFaultBlueLimit) && next[kBlueChannel] > 0)
    throw ProtocolError("blue-limit", "blue exposure limit reached: blue stays off until CLEAR");
}

void LedFirmware::updatePhysics(Micros now, std::vector<std::string>& events) {
  const double dt = static_cast<double>(std::max<Micros>(0, now - physicsAt_)) * 1e-6;
  physicsAt_ = std::max(physicsAt_, now);
  if (dt <= 0) return;
  const double k = 1.0 - std::exp(-dt / options_.thermalTauS);
  for (std::size_t c = 0; c < kChannelCount; ++c) {
    const double target =
        options_.ambientC + options_.riseAtFullC * levels_[c] / static_cast<double>(kMaxLevel);
    temperature_[c] += (target - temperature_[c]) * k;
  }
  // Leaky integral of blue duty over time: the photobiological dose the limit bounds.
  // (exact for a level held constant over dt).
  const double decay = std::exp(-dt / options_.blueWindowS);
  blueDose_ = blueDose_ * decay + options_.blueWindowS * (1 - decay) * levels_[kBlueChannel] /
                                      static_cast<double>(kMaxLevel);
  if (blueDose_ > options_.blueLimit && levels_[kBlueChannel] > 0) {
    faults_ |= kFaultBlueLimit;
    if (!timeline_.empty()) {  // a run stops as on any abort: everything off
      lightsOff(now, events, "blue-limit");
    } else {  // a manual setting loses only its blue
      Levels next = levels_;
      next[kBlueChannel] = 0;
      apply(next, -1);
    }
    events.push_back(concat("! FAULT code=blue-limit dose=", fixedPoint(blueDose_, 3),
                            " limit=", fixedPoint(options_.blueLimit, 3), " t=", now));
  }
  const auto hottest = std::max_element(temperature_.begin(), temperature_.end());
  if (*hottest > options_.overTemperatureC && !(faults_ & kFaultOverTemperature)) {
    faults_ |= kFaultOverTemperature;
    const auto c = static_cast<std::size_t>(hottest - temperature_.begin());
    lightsOff(now, events, "over-temperature");
    events.push_back(concat("! FAULT code=over-temperature channel=", kChannels[c],
                            " temp=", fixedPoint(*hottest, 1), " t=", now));
  }
}

std::vector<std::string> LedFirmware::advance(Micros now) {
  std::vector<std::string> events;
  // Sequence actions in time order, each with the physics brought up to its time.
  while (!timeline_.empty() && timeline_.front().at <= now) {
    const Action a = timeline_.front();
    timeline_.erase(timeline_.begin());
    updatePhysics(a.at, events);
    if (timeline_.empty() && a.kind != Action::Kind::Done) break;  // a fault aborted the run
    const Step& s = sequence_[static_cast<std::size_t>(a.step)];
    switch (a.kind) {
      case Action::Kind::Recall:
        apply(presets_[static_cast<std::size_t>(s.preset)], s.preset);
        events.push_back(concat("! STEP n=", a.step + 1, " preset=", s.preset, " t=", a.at));
        break;
      case Action::Kind::Fire:
        events.push_back(concat("! SHOT step=", a.step + 1, " cams=", hex(s.cameras), " t=", a.at));
        break;
      case Action::Kind::XSync:
        events.push_back(concat("! XSYNC step=", a.step + 1, " cam=", a.camera, " t=", a.at));
        if (shutterListener_) shutterListener_(a.camera, levels_);
        break;
      case Action::Kind::Dark:  // the last hold is over: the lights go off on time
        apply(Levels{}, 0);
        break;
      case Action::Kind::Done:
        events.push_back(concat("! DONE steps=", sequence_.size(), " t=", a.at));
        break;
    }
  }
  updatePhysics(now, events);
  if (watchdogUs_ > 0 && !watchdogTripped_ && now - lastRequest_ > watchdogUs_) {
    watchdogTripped_ = true;
    faults_ |= kFaultWatchdog;
    lightsOff(now, events, "watchdog");
    events.push_back(
        concat("! WATCHDOG lights=off silent_ms=", (now - lastRequest_) / 1000, " t=", now));
  }
  return events;
}

std::vector<std::string> LedFirmware::Response::lines() const {
  std::vector<std::string> out = due;
  out.push_back(reply);
  out.insert(out.end(), caused.begin(), caused.end());
  return out;
}

LedFirmware::Response LedFirmware::handle(std::string_view line, Micros now) {
  Response out;
  out.due = advance(now);
  Request r;
  try {
    r = parseRequest(line);
  } catch (const ProtocolError& e) {
    out.reply = concat("0 ERR ", e.code(), " ", e.what());
    return out;
  }
  lastRequest_ = now;
  watchdogTripped_ = false;
  try {
    out.reply = concat(r.id, " OK", execute(r, now, out.caused));
  } catch (const ProtocolError& e) {
    out.reply = concat(r.id, " ERR ", e.code(), " ", e.what());
  }
  return out;
}

void LedFirmware::noArgs(const Request& r) {
  if (!r.args.empty()) throw ProtocolError("syntax", concat(r.command, " takes no arguments"));
}

void LedFirmware::requireIdle() const {
  if (!timeline_.empty()) throw ProtocolError("busy", "a sequence is running (ABORT stops it)");
}

// One handler per command of protocol v1 (docs/led-protocol.md).
std::string LedFirmware::execute(const Request& r, Micros now, std::vector<std::string>& events) {
  using Handler = std::string (LedFirmware::*)(const Call&);
  static const std::map<std::string_view, Handler> kHandlers = {
      {"HELLO", &LedFirmware::onHello},   {"PING", &LedFirmware::onPing},
      {"STATUS", &LedFirmware::onStatus}, {"SET", &LedFirmware::onSetLevels},
      {"MIX", &LedFirmware::onSetLevels}, {"GAIN", &LedFirmware::onGain},
      {"PRESET", &LedFirmware::onPreset}, {"OFF", &LedFirmware::onOff},
      {"SEQ", &LedFirmware::onSequence},  {"RUN", &LedFirmware::onRun},
      {"ABORT", &LedFirmware::onAbort},   {"WATCHDOG", &LedFirmware::onWatchdog},
      {"CLEAR", &LedFirmware::onClear},
  };
  const auto it = kHandlers.find(r.command);
  if (it == kHandlers.end())
    throw ProtocolError("unknown-command", concat("unknown command '", r.command, "'"));
  return (this->*(it->second))(Call{r, now, events});
}

std::string LedFirmware::onHello(const Call& call) {
  noArgs(call.r);
  std::string channels;
  for (const char* n : kChannels) channels += (channels.empty() ? "" : ",") + std::string(n);
  return concat(" LEDSPHERE proto=", kProtocolVersion, " fw=", options_.firmwareVersion,
                " uid=", options_.uid, " channels=", channels, " cams=", kCameraOutputs,
                " max_level=", kMaxLevel);
}

std::string LedFirmware::onPing(const Call& call) {
  noArgs(call.r);
  return concat(" t=", call.now);
}

std::string LedFirmware::onStatus(const Call& call) {
  noArgs(call.r);
  std::string s = concat(" preset=", preset_ < 0 ? std::string("none") : concat(preset_));
  for (std::size_t i = 0; i < kChannelCount; ++i) s += concat(" ", kChannels[i], "=", levels_[i]);
  std::string temps;
  for (double t : temperature_) temps += (temps.empty() ? "" : ",") + fixedPoint(t, 2);
  return s + concat(" temp=", temps, " vin=", fixedPoint(options_.supplyV, 2), " fault=0x",
                    hex(faults_), " faults=", faultNames(faults_),
                    " running=", timeline_.empty() ? 0 : 1, " blue_dose=", fixedPoint(blueDose_, 4),
                    " blue_limit=", fixedPoint(options_.blueLimit, 3),
                    " blue_window_s=", fixedPoint(options_.blueWindowS, 1),
                    " watchdog_ms=", watchdogUs_ / 1000, " t=", call.now);
}

std::string LedFirmware::onSetLevels(const Call& call) {
  requireIdle();
  if (call.r.args.empty())
    throw ProtocolError("syntax", concat(call.r.command, " needs CHANNEL=VALUE pairs"));
  Levels next = levels_;
  const Levels given = levelsFrom(parseFields(call.r.args), call.r.command == "MIX");
  for (const auto& [name, value] : parseFields(call.r.args))
    next[static_cast<std::size_t>(channelIndex(name))] =
        given[static_cast<std::size_t>(channelIndex(name))];
  requireNoFault(next);
  apply(next, -1);
  return "";
}

std::string LedFirmware::onGain(const Call& call) {
  if (call.r.args.size() == 1 && call.r.args[0] == "?") {
    std::string s;
    for (std::size_t i = 0; i < kChannelCount; ++i)
      s += concat(" ", kChannels[i], "=", fixedPoint(gain_[i], 6));
    return s;
  }
  if (call.r.args.empty()) throw ProtocolError("syntax", "GAIN needs CHANNEL=GAIN pairs or ?");
  auto next = gain_;
  for (const auto& [name, value] : parseFields(call.r.args)) {
    const int ch = channelIndex(name);
    if (ch < 0) throw ProtocolError("bad-channel", concat("no channel '", name, "'"));
    next[static_cast<std::size_t>(ch)] = parseDecimal(value, 1e-6, 1e6, name);
  }
  gain_ = next;
  return "";
}

std::string LedFirmware::onPreset(const Call& call) {
  if (call.r.args.size() < 2) throw ProtocolError("syntax", "PRESET DEF|MIX|RECALL|GET N ...");
  const std::string& verb = call.r.args[0];
  if (verb != "DEF" && verb != "MIX" && verb != "RECALL" && verb != "GET")
    throw ProtocolError("syntax",
                        concat("PRESET verb '", verb, "': expected DEF, MIX, RECALL or GET"));
  const auto n = static_cast<std::size_t>(parseInteger(call.r.args[1], 0, kMaxPreset, "preset"));
  if (verb == "DEF" || verb == "MIX") {  // levels, or weights through the channel gains
    requireIdle();  // a running sequence's dose was checked against the presets it started with
    if (n == 0) throw ProtocolError("bad-preset", "preset 0 is the fixed all-off preset");
    presets_[n] = levelsFrom(parseFields(call.r.args, 2), verb == "MIX");
    defined_[n] = true;
    return concat(" n=", n);
  }
  if (!defined_[n]) throw ProtocolError("bad-preset", concat("preset ", n, " is not defined"));
  if (verb == "GET") {
    if (call.r.args.size() != 2) throw ProtocolError("syntax", "PRESET GET N");
    std::string s = concat(" n=", n);
    for (std::size_t i = 0; i < kChannelCount; ++i)
      s += concat(" ", kChannels[i], "=", presets_[n][i]);
    return s;
  }
  if (verb == "RECALL") {
    if (call.r.args.size() != 2) throw ProtocolError("syntax", "PRESET RECALL N");
    requireIdle();
    requireNoFault(presets_[n]);
    apply(presets_[n], static_cast<int>(n));
    return concat(" n=", n);
  }
  throw ProtocolError("syntax",
                      concat("PRESET verb '", verb, "': expected DEF, MIX, RECALL or GET"));
}

std::string LedFirmware::onOff(const Call& call) {
  noArgs(call.r);
  lightsOff(call.now, call.events, "off");
  return "";
}

std::string LedFirmware::onSequence(const Call& call) {
  requireIdle();
  if (call.r.args.empty() || call.r.args.size() > 16)
    throw ProtocolError("syntax", "SEQ needs 1 to 16 steps PRESET:settle=MS:fire=HEX:hold=MS");
  std::vector<Step> steps;
  for (const std::string& spec : call.r.args) {
    Step s;
    std::size_t start = 0;
    bool first = true;
    while (start <= spec.size()) {
      const std::size_t colon = std::min(spec.find(':', start), spec.size());
      const std::string_view part = std::string_view(spec).substr(start, colon - start);
      if (first) {
        s.preset = static_cast<int>(parseInteger(part, 0, kMaxPreset, "step preset"));
        if (!defined_[static_cast<std::size_t>(s.preset)])
          throw ProtocolError("bad-preset", concat("preset ", s.preset, " is not defined"));
        first = false;
      } else {
        const std::size_t eq = part.find('=');
        const std::string_view key = part.substr(0, eq),
                               value = eq == std::string_view::npos ? "" : part.substr(eq + 1);
        if (key == "settle")
          s.settleUs = milliseconds(value, "settle");
        else if (key == "hold")
          s.holdUs = milliseconds(value, "hold");
        else if (key == "fire") {
          unsigned mask = 0;
          const auto [end, ec] =
              std::from_chars(value.data(), value.data() + value.size(), mask, 16);
          if (ec != std::errc() || end != value.data() + value.size() || value.empty() ||
              mask >= (1u << kCameraOutputs))
            throw ProtocolError("bad-value", concat("fire mask '", value, "' is not hex 0..1FF"));
          s.cameras = mask;
        } else {
          throw ProtocolError("syntax",
                              concat("step field '", key, "': expected settle, fire, hold"));
        }
      }
      start = colon + 1;
    }
    steps.push_back(s);
  }
  sequence_ = std::move(steps);
  return concat(" steps=", sequence_.size());
}

std::string LedFirmware::onRun(const Call& call) {
  noArgs(call.r);
  requireIdle();
  if (sequence_.empty()) throw ProtocolError("no-sequence", "no sequence defined (SEQ)");
  // The run's blue dose is known in advance: refuse a run that would pass the limit.
  double planned = 0;
  Micros t = call.now;
  std::vector<Action> timeline;
  for (std::size_t i = 0; i < sequence_.size(); ++i) {
    const Step& s = sequence_[i];
    requireNoFault(presets_[static_cast<std::size_t>(s.preset)]);
    planned += static_cast<double>(s.settleUs + s.holdUs) * 1e-6 *
               presets_[static_cast<std::size_t>(s.preset)][kBlueChannel] / kMaxLevel;
    const int step = static_cast<int>(i);
    timeline.push_back({t, Action::Kind::Recall, step, 0});
    const Micros fire = t + s.settleUs;
    if (s.cameras) {
      timeline.push_back({fire, Action::Kind::Fire, step, 0});
      for (int cam = 0; cam < kCameraOutputs; ++cam)
        if (s.cameras & (1u << cam))
          timeline.push_back({fire + options_.shutterLagUs[static_cast<std::size_t>(cam)],
                              Action::Kind::XSync, step, cam});
    }
    t = fire + s.holdUs;
  }
  // The run ends after its last step's hold and after the last X-sync, whichever is later, so
  // that no camera's X-sync is reported after DONE or lost.
  Micros end = t;
  for (const Action& a : timeline) end = std::max(end, a.at);
  timeline.push_back({t, Action::Kind::Dark, static_cast<int>(sequence_.size()) - 1, 0});
  timeline.push_back({end, Action::Kind::Done, static_cast<int>(sequence_.size()) - 1, 0});
  if (planned > 0 && blueDose_ + planned > options_.blueLimit)
    throw ProtocolError("blue-limit",
                        concat("the sequence's blue dose ", fixedPoint(planned, 3), " on top of ",
                               fixedPoint(blueDose_, 3), " would pass the limit ",
                               fixedPoint(options_.blueLimit, 3)));
  std::stable_sort(timeline.begin(), timeline.end(),
                   [](const Action& a, const Action& b) { return a.at < b.at; });
  timeline_ = std::move(timeline);
  const std::vector<std::string> first = advance(call.now);  // step 1 starts call.now
  call.events.insert(call.events.end(), first.begin(), first.end());
  return concat(" steps=", sequence_.size(), " end=", end);
}

std::string LedFirmware::onAbort(const Call& call) {
  noArgs(call.r);
  const bool was = !timeline_.empty();
  if (was) lightsOff(call.now, call.events, "abort");
  return concat(" aborted=", was ? 1 : 0);
}

std::string LedFirmware::onWatchdog(const Call& call) {
  if (call.r.args.size() != 1) throw ProtocolError("syntax", "WATCHDOG MS (0: off)");
  watchdogUs_ = milliseconds(call.r.args[0], "watchdog timeout");
  return concat(" ms=", watchdogUs_ / 1000);
}

std::string LedFirmware::onClear(const Call& call) {
  noArgs(call.r);
  const auto hottest = *std::max_element(temperature_.begin(), temperature_.end());
  unsigned keep = 0;
  if ((faults_ & kFaultOverTemperature) && hottest > options_.overTemperatureC - 5)
    keep |= kFaultOverTemperature;
  if ((faults_ & kFaultBlueLimit) && blueDose_ > 0.5 * options_.blueLimit) keep |= kFaultBlueLimit;
  faults_ = keep;
  return concat(" fault=0x", hex(faults_), " faults=", faultNames(faults_));
}

}  // namespace skin::led
