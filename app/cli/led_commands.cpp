// skinstudio led list|status|set|preset|sequence|emulate: the LED sphere controller (protocol v1,
// docs/led-protocol.md) and its firmware emulator.
#include <atomic>
#include <csignal>
#include <iostream>
#include <sstream>

#include "app/cli/command.h"
#include "core/rig/rig_profile.h"
#include "core/util/parse.h"
#include "hardware/led/led_controller.h"
#include "hardware/led/pty_emulator.h"
#include "hardware/led/sphere_presets.h"
#include "hardware/runtime_info.h"

namespace skin::cli {
namespace {

const Option kPort{"port", "PATH|NAME|serial:SN|usb[:VID:PID]",
                   "the controller: a serial port (a pseudo-terminal by path) or USB vendor class",
                   ""};
const Option kTimeout{"timeout", "MS", "reply timeout per attempt",
                      std::to_string(led::LedController::Options{}.timeoutMs)};
const Option kBlue{"blue", "W", "blue LED weight added for d65m-blue, before scaling", "1"};

using hardware::ensureQtApplication;

std::unique_ptr<led::LedController> connect(const Args& a) {
  ensureQtApplication();
  led::LedController::Options o;
  const double timeout = a.number("timeout");
  if (!(timeout >= 1 && timeout <= 60000)) throw UsageError("--timeout: 1..60000 ms");
  o.timeoutMs = static_cast<int>(timeout);
  auto c = std::make_unique<led::LedController>(o);
  c->open(a.value("port"));
  return c;
}

nlohmann::json weightsJson(const std::map<std::string, double>& w) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : w) j[k] = v;
  return j;
}

// Defines presets 1 (d65m) and 2 (d65m-blue) from the rig profile.
nlohmann::json definePresets(led::LedController& c, const Args& a) {
  const led::SpherePresets p = led::spherePresets(rigProfileOf(a), a.number("blue"));
  c.definePreset(led::kPresetD65Metamer, p.d65m);
  c.definePreset(led::kPresetD65MetamerBlue, p.d65mBlue);
  return {{"d65m", weightsJson(p.d65m)}, {"d65m-blue", weightsJson(p.d65mBlue)}};
}

std::string stateText(const nlohmann::json& s) {
  std::ostringstream o;
  o << "preset " << s["preset"].get<std::string>() << ", levels";
  for (const char* channel : led::kChannels) o << " " << channel << "=" << s["levels"][channel];
  o << "\ntemperatures (C):";
  for (const auto& t : s["temperatures_c"]) o << " " << formatNumber(t.get<double>(), 4);
  o << "\nsupply " << formatNumber(s["supply_v"].get<double>(), 4) << " V, faults "
    << s["faults"].get<std::string>() << ", blue dose "
    << formatNumber(s["blue_dose"].get<double>(), 4) << " of "
    << formatNumber(s["blue_limit"].get<double>(), 4) << ", sequence "
    << (s["running"].get<bool>() ? "running" : "idle") << "\n";
  return o.str();
}

nlohmann::json runList(const Args&) {
  ensureQtApplication();
  nlohmann::json ports = nlohmann::json::array();
  for (const led::PortInfo& p : led::listPorts())
    ports.push_back({{"path", p.path},
                     {"description", p.description},
                     {"manufacturer", p.manufacturer},
                     {"serial_number", p.serialNumber},
                     {"vendor_id", p.vendorId},
                     {"product_id", p.productId},
                     {"controller", p.controller}});
  return {{"ports", ports}};
}

std::string listText(const nlohmann::json& r) {
  std::ostringstream o;
  for (const auto& p : r["ports"]) {
    o << p["path"].get<std::string>() << (p["controller"].get<bool>() ? "  [LED controller]" : "")
      << "  " << p["description"].get<std::string>();
    if (!p["serial_number"].get<std::string>().empty())
      o << "  serial:" << p["serial_number"].get<std::string>();
    o << "\n";
  }
  if (r["ports"].empty()) o << "no serial ports\n";
  o << "(pseudo-terminals, such as the emulator's, are not listed: open them by path)\n";
  return o.str();
}

nlohmann::json runStatus(const Args& a) {
  auto c = connect(a);
  nlohmann::json s = c->status().toJson();
  s["port"] = c->port();
  nlohmann::json id = nlohmann::json::object();
  for (const auto& [k, v] : c->identity()) id[k] = v;
  s["identity"] = id;
  return s;
}

nlohmann::json runSet(const Args& a) {
  const auto weights = parseLedWeights(a.positional().at(0));
  for (const auto& [k, w] : weights)
    if (w > 1) fail("LED weight ", k, "=", w, " is above 1 (full duty)");
  auto c = connect(a);
  c->setWeights(weights);
  return c->status().toJson();
}

nlohmann::json runPreset(const Args& a) {
  const std::string name = a.positional().at(0);
  auto c = connect(a);
  nlohmann::json out;
  if (name == "off") {
    c->off();
  } else {
    const int n = led::presetNumber(name);
    out["weights"] = definePresets(*c, a);
    c->recallPreset(n);
  }
  out["state"] = c->status().toJson();
  return out;
}

nlohmann::json runSequence(const Args& a) {
  // "d65m:settle=50:fire=1FF:hold=250,d65m-blue:..." with preset names or numbers.
  std::vector<std::string> steps;
  const std::string text = a.value("steps");
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    std::string step = text.substr(start, comma - start);
    start = comma + 1;
    const std::size_t colon = std::min(step.find(':'), step.size());
    const std::string preset = step.substr(0, colon);
    if (preset == "d65m" || preset == "d65m-blue")
      step = std::to_string(led::presetNumber(preset)) + step.substr(colon);
    steps.push_back(step);
  }
  if (steps.empty()) throw UsageError("--steps: no steps given");
  const double wait = a.number("wait");
  if (!(wait > 0 && wait <= 3600)) throw UsageError("--wait: 0..3600 s");
  auto c = connect(a);
  const nlohmann::json weights = definePresets(*c, a);
  c->defineSequence(steps);
  c->takeEvents();
  const led::Fields run = c->run();
  // From here on a failure must not leave the sequence running unattended.
  struct AbortUnlessDone {
    led::LedController& controller;
    bool done = false;
    ~AbortUnlessDone() {
      if (done) return;
      try {
        controller.request("ABORT");
      } catch (const Error&) {
      }
    }
  } guard{*c};
  const auto done =
      c->waitForEvent(std::vector<std::string>{"DONE", "ABORTED"}, static_cast<int>(wait * 1000));
  nlohmann::json events = nlohmann::json::array();
  for (const led::Message& m : c->takeEvents()) {
    nlohmann::json e = {{"event", m.name}};
    for (const auto& [k, v] : m.fields) e[k] = v;
    events.push_back(e);
  }
  if (!done)
    fail("LED controller on ", c->port(), ": the sequence did not finish within ", wait, " s");
  if (done->name == "ABORTED")
    fail("LED controller on ", c->port(), ": the sequence was aborted (",
         done->fields.count("reason") ? done->fields.at("reason") : "no reason given", ")");
  guard.done = true;
  return {{"steps", steps}, {"weights", weights}, {"events", events}};
}

std::string sequenceText(const nlohmann::json& r) {
  std::ostringstream o;
  for (const auto& e : r["events"]) {
    o << e["event"].get<std::string>();
    for (const auto& [k, v] : e.items())
      if (k != "event") o << " " << k << "=" << v.get<std::string>();
    o << "\n";
  }
  return o.str();
}

std::atomic<bool> gStop{false};
extern "C" void onStopSignal(int) {
  gStop = true;
}

nlohmann::json runEmulate(const Args& a) {
  led::FirmwareOptions fw;
  if (auto uid = a.get("uid")) fw.uid = *uid;
  if (a.get("blue-limit")) {
    fw.blueLimit = a.number("blue-limit");
    if (!(fw.blueLimit > 0)) throw UsageError("--blue-limit must be positive");
  }
  const led::FaultSpec faults = led::FaultSpec::parse(a.get("faults").value_or(""));
  led::PtyEmulator emulator(fw, faults, a.get("link").value_or(""));
  struct sigaction action {};
  action.sa_handler = onStopSignal;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  // The path alone on stdout, first, so that scripts can read it; the rest goes to stderr.
  std::cout << emulator.devicePath() << std::endl;
  std::cerr << "skinstudio: LED controller emulator (protocol v" << led::kProtocolVersion << ") on "
            << emulator.slavePath() << "; Ctrl-C stops\n";
  emulator.serve(gStop, [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; });
  return {{"port", emulator.devicePath()}, {"stopped", true}};
}

}  // namespace

std::vector<Command> ledCommands() {
  std::vector<Command> out;
  out.push_back({{"led", "list"},
                 "list serial ports, marking LED controllers by their USB VID:PID",
                 "",
                 "The emulator's pseudo-terminal is not enumerated by the system: open it by "
                 "path.",
                 {},
                 0,
                 0,
                 runList,
                 listText});
  out.push_back({{"led", "status"},
                 "the controller's preset, levels, temperatures, supply, faults and blue dose",
                 "",
                 "",
                 {kPort, kTimeout},
                 0,
                 0,
                 runStatus,
                 stateText});
  out.push_back({{"led", "set"},
                 "drive the LEDs with relative weights (through the controller's gains)",
                 "W27=0.1,W57=0.3,...",
                 "Weights are fractions of full duty after the per-channel calibration gain; "
                 "channels not named keep their level.",
                 {kPort, kTimeout},
                 1,
                 1,
                 runSet,
                 stateText});
  out.push_back({{"led", "preset"},
                 "switch to a capture light: d65m, d65m-blue or off",
                 "d65m|d65m-blue|off",
                 "d65m is the rig profile's broadband light (the D65 metamer); d65m-blue is "
                 "delta times it plus the blue LED (Eq. 1). Both are stored as presets 1 and 2 "
                 "and switched atomically.",
                 {kPort, kTimeout, kRig, kBlue},
                 1,
                 1,
                 runPreset,
                 [](const nlohmann::json& r) { return stateText(r["state"]); }});
  out.push_back({{"led", "sequence"},
                 "run a capture sequence and print its step, shot and X-sync events",
                 "",
                 "Steps are PRESET:settle=MS:fire=HEX:hold=MS separated by commas; PRESET is "
                 "d65m, d65m-blue or a stored preset number; fire is the camera output mask "
                 "(1FF: all nine).",
                 {kPort,
                  kTimeout,
                  kRig,
                  kBlue,
                  {"steps", "STEPS", "the sequence",
                   "d65m:settle=50:fire=1FF:hold=250,d65m-blue:settle=50:fire=1FF:hold=250"},
                  {"wait", "S", "how long to wait for the sequence to finish", "10"}},
                 0,
                 0,
                 runSequence,
                 sequenceText});
  out.push_back({{"led", "emulate"},
                 "serve the controller firmware emulator on a pseudo-terminal",
                 "",
                 "Prints the device path on stdout, then serves protocol v1 until SIGINT or "
                 "SIGTERM. Faults: drop=P, garbage=P, delay=MSms, disconnect-after=N (unplug "
                 "and replug after N requests), overtemp-after=Ss, seed=N.",
                 {{"pty", "", "serve on a pseudo-terminal (the only transport emulated)", ""},
                  {"link", "PATH", "also reachable at this symlink, kept across replugs", ""},
                  {"faults", "SPEC", "faults to inject, e.g. drop=0.1,delay=20ms", ""},
                  {"uid", "ID", "the unique id HELLO reports", ""},
                  {"blue-limit", "S", "blue dose limit: full-intensity seconds, leaky over 60 s",
                   formatNumber(led::FirmwareOptions{}.blueLimit)}},
                 0,
                 0,
                 runEmulate,
                 [](const nlohmann::json&) { return std::string("stopped\n"); }});
  return out;
}

}  // namespace skin::cli
