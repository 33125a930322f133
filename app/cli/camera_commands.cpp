// skinstudio camera emulate|list|name|config|capture|liveview: the nine-camera rig through
// libgphoto2 (docs/hardware.md). With no camera found and none configured, the commands start the
// built-in emulated rig (nine Canon EOS emulators and the LED controller emulator) in-process and
// drive it through the same libgphoto2 path.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "app/cli/rig_args.h"
#include "core/sim/subject.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"
#include "hardware/capture/rig_connection.h"
#include "hardware/capture/sphere_lights.h"
#include "hardware/led/protocol.h"
#include "hardware/led/sphere_presets.h"

namespace skin::cli {
namespace {

using namespace skin::camera;

std::atomic<bool> gStop{false};
void onStopSignal(int) {
  gStop = true;
}

}  // namespace

const Option kCameraPorts{
    "port", "LIST",
    "PTP/IP cameras (ptpip:HOST:PORT:PORT, comma separated) besides USB ones; "
    "default: $SKINSTUDIO_CAMERA_PORTS, else running `camera emulate`",
    ""};
const Option kCaptureTarget{"capture-target", "card|sdram",
                            "where shots are stored before the download (process-wide)",
                            camera::RigOptions{}.captureTarget};
const Option kCallTimeout{"call-timeout", "S", "watchdog: a camera call longer than this is hung",
                          formatNumber(camera::RigOptions{}.callTimeoutS, 6)};
const Option kEmulated{"emulated", "",
                       "use the built-in emulated rig (Canon EOS emulators and the LED controller "
                       "emulator) without looking for cameras",
                       ""};

const Option kLedPort{"led-port", "PATH",
                      "the LED controller (default: the announced or built-in one)", ""};

// The rig a command drives: the emulated one with --emulated; else the configured or found
// cameras, or the built-in emulated rig when there are none (connectRig's notice, on stderr).
capture::RigConnection openRig(const Args& a) {
  capture::RigConnectionOptions o;
  if (a.has("emulated")) {
    if (a.has("port")) throw UsageError("--emulated and --port exclude each other");
    o.source = capture::RigSource::Emulated;
  }
  if (auto p = a.get("port"); p && !p->empty()) o.ptpipPorts = splitList(*p);
  if (auto led = a.get("led-port"); led && !led->empty()) o.ledPort = *led;
  o.rig.captureTarget = a.value("capture-target");
  if (o.rig.captureTarget != "card" && o.rig.captureTarget != "sdram")
    throw UsageError("--capture-target: expected card or sdram");
  o.rig.callTimeoutS = a.number("call-timeout");
  if (!(o.rig.callTimeoutS >= 1 && o.rig.callTimeoutS <= 600))
    throw UsageError("--call-timeout: 1..600 s");
  o.rig.log = [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; };
  o.names = camera::CameraNames::load();
  // The built-in emulated rig's size, where the command offers it (capture session).
  if (auto count = a.get("emulate-count"))
    o.builtInCount = static_cast<int>(a.wholeNumber("emulate-count", 1, 9));
  if (auto size = a.get("emulate-size")) {
    const std::vector<double> wh = parseNumberList(*size, 'x', 2, "--emulate-size");
    Scene scene = camera::defaultEmulatorScene();
    scene.subject.width = static_cast<int>(requireWholeNumber(wh[0], 16, 8192, "--emulate-size"));
    scene.subject.height = static_cast<int>(requireWholeNumber(wh[1], 16, 8192, "--emulate-size"));
    o.builtInScene = scene;
  }
  return capture::connectRig(std::move(o));
}

namespace {

nlohmann::json camerasJson(const CameraRig& rig) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& c : rig.cameras()) list.push_back(c.toJson());
  return list;
}

nlohmann::json runList(const Args& a) {
  capture::RigConnection s = openRig(a);
  return {{"cameras", camerasJson(*s.rig)}, {"emulated", s.emulated}, {"advice", s.rig->advice()}};
}

std::string listText(const nlohmann::json& r) {
  std::ostringstream o;
  for (const auto& c : r["cameras"])
    o << c["name"].get<std::string>() << "  "
      << (c["product"].get<std::string>().empty() ? c["model"] : c["product"]).get<std::string>()
      << "  " << c["port"].get<std::string>() << "  serial " << c["serial"].get<std::string>()
      << "\n";
  o << r["cameras"].size() << " camera(s)"
    << (r["emulated"].get<bool>() ? " (built-in emulated rig)" : "") << "\n";
  for (const auto& advice : r["advice"]) o << "advice: " << advice.get<std::string>() << "\n";
  return o.str();
}

nlohmann::json runName(const Args& a) {
  CameraNames names = CameraNames::load();
  names.set(a.positional().at(0), a.positional().at(1));
  names.save();
  return {{"serial", a.positional().at(0)},
          {"name", a.positional().at(1)},
          {"file", CameraNames::defaultPath().string()}};
}

std::vector<std::pair<std::string, std::string>> settingsOf(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const std::string& item : splitList(text)) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw UsageError("--set: expected KEY=VALUE, got '" + item + "'");
    out.emplace_back(item.substr(0, eq), item.substr(eq + 1));
  }
  return out;
}

nlohmann::json runConfig(const Args& a) {
  capture::RigConnection s = openRig(a);
  nlohmann::json out = {{"cameras", camerasJson(*s.rig)}};
  if (auto set = a.get("set"); set && !set->empty()) {
    nlohmann::json checks = nlohmann::json::array();
    bool allOk = true;
    for (const auto& c : s.rig->configure(settingsOf(*set))) {
      nlohmann::json j = {{"camera", c.camera},
                          {"key", c.key},
                          {"wanted", c.wanted},
                          {"read_back", c.readBack},
                          {"ok", c.ok()}};
      if (!c.error.empty()) j["error"] = c.error;
      allOk = allOk && c.ok();
      checks.push_back(j);
    }
    out["settings"] = checks;
    if (!allOk) {
      std::cerr << "skinstudio: some settings did not take:\n";
      for (const auto& c : checks)
        if (!c["ok"].get<bool>())
          std::cerr << "  " << c["camera"].get<std::string>() << ": " << c["key"].get<std::string>()
                    << " = '" << c["read_back"].get<std::string>() << "'"
                    << (c.contains("error") ? " (" + c["error"].get<std::string>() + ")" : "")
                    << "\n";
      out["failed"] = true;
    }
  }
  if (auto get = a.get("get"); get && !get->empty()) {
    nlohmann::json values = nlohmann::json::object();
    for (std::size_t i = 0; i < s.rig->cameras().size(); ++i) {
      nlohmann::json v = nlohmann::json::object();
      for (const auto& key : splitList(*get)) v[key] = s.rig->setting(static_cast<int>(i), key);
      values[s.rig->cameras()[i].name] = v;
    }
    out["values"] = values;
  }
  if (a.has("list")) out["names"] = s.rig->settingNames(0);
  if (out.value("failed", false)) fail("camera config: settings were not applied on every camera");
  return out;
}

std::string configText(const nlohmann::json& r) {
  std::ostringstream o;
  if (r.contains("settings"))
    for (const auto& c : r["settings"])
      o << c["camera"].get<std::string>() << ": " << c["key"].get<std::string>() << " = "
        << c["read_back"].get<std::string>() << (c["ok"].get<bool>() ? "" : "  (MISMATCH)") << "\n";
  if (r.contains("values"))
    for (const auto& [camera, v] : r["values"].items())
      for (const auto& [key, value] : v.items())
        o << camera << ": " << key << " = " << value.get<std::string>() << "\n";
  if (r.contains("names"))
    for (const auto& n : r["names"]) o << n.get<std::string>() << "\n";
  return o.str();
}

nlohmann::json runCapture(const Args& a) {
  if (!a.has("all")) throw UsageError("camera capture: --all is required (every camera fires)");
  const std::filesystem::path dir = a.value("output");
  std::error_code ec;
  if (std::filesystem::exists(dir, ec))
    fail(dir.string(), ": exists (a capture never writes into an existing folder)");
  const std::optional<Trigger> trigger = parseTrigger(a.value("trigger"));
  if (!trigger) throw UsageError("--trigger: expected software or hardware");
  CaptureOptions o;
  o.filesPerCamera = static_cast<int>(a.wholeNumber("files", 1, 2));
  o.keepOnCard = a.has("keep-on-card");
  capture::RigConnection s = openRig(a);
  const std::string preset = a.value("preset");
  led::presetNumber(preset);  // validates the name
  if (*trigger == Trigger::Hardware) {
    const std::string port = s.ledPort;
    const int n = static_cast<int>(s.rig->cameras().size());
    if (port.empty())
      throw UsageError(
          "--trigger hardware: no LED controller (give --led-port, or run "
          "`camera emulate --led`)");
    if (n > led::kCameraOutputs)
      fail("--trigger hardware: ", n, " cameras but the LED controller has ", led::kCameraOutputs,
           " camera outputs");
    const RigProfile rig = rigProfileOf(a);
    o.fire = [port, preset, n, rig] {
      capture::SphereLights lights(port, rig);
      capture::LightSetting light;
      light.preset = preset;
      return lights.fire(light, n);
    };
  }
  std::filesystem::create_directories(dir);
  CliJob job("downloading");
  const CaptureReport report = s.rig->capture(dir, o, job.ctx);
  nlohmann::json r = report.toJson();
  r["output"] = dir.string();
  r["emulated"] = s.emulated;
  r["preset"] = preset;
  nlohmann::json manifest = {{"format", "skinstudio-camera-capture"},
                             {"version", 1},
                             {"cameras", camerasJson(*s.rig)},
                             {"capture", r}};
  writeFileAtomic(dir / "capture.json", jsonText(manifest, 2) + "\n");
  if (!report.complete()) {
    std::cerr << "skinstudio: capture incomplete:\n";
    for (const auto& c : report.cameras)
      if (!c.error.empty()) std::cerr << "  " << c.camera << ": " << c.error << "\n";
    fail("camera capture: ", dir.string(),
         ": not every camera delivered its files (the files that "
         "arrived are kept, see capture.json)");
  }
  return r;
}

std::string captureText(const nlohmann::json& r) {
  std::ostringstream o;
  std::size_t files = 0;
  for (const auto& c : r["cameras"]) files += c["files"].size();
  o << r["output"].get<std::string>() << ": " << files << " file(s) from " << r["cameras"].size()
    << " camera(s), " << r["trigger"].get<std::string>() << " trigger, spread "
    << formatNumber(r["spread_s"].get<double>() * 1000, 4) << " ms, "
    << formatNumber(r["seconds"].get<double>(), 4) << " s to disk\n";
  return o.str();
}

nlohmann::json runLiveView(const Args& a) {
  const std::filesystem::path dir = a.value("output");
  std::error_code ec;
  if (std::filesystem::exists(dir, ec) && !std::filesystem::is_empty(dir, ec))
    fail(dir.string(), ": exists and is not empty");
  const int frames = static_cast<int>(a.wholeNumber("frames", 1, 100000));
  const double fps = a.number("fps");
  if (!(fps > 0 && fps <= 120)) throw UsageError("--fps: 0..120");
  capture::RigConnection s = openRig(a);
  const int camera = s.rig->indexOf(a.value("camera"));
  std::filesystem::create_directories(dir);
  const auto t0 = std::chrono::steady_clock::now();
  CliJob job("live view");
  const auto files = s.rig->liveView(camera, frames, fps, dir, job.ctx);
  // The rate between the first frame and the last (the first is taken at once).
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double rate = frames > 1 ? (frames - 1) / std::max(seconds, 1e-9) : 0.0;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& f : files) list.push_back(f.filename().string());
  return {{"camera", s.rig->cameras()[static_cast<std::size_t>(camera)].name},
          {"frames", list},
          {"output", dir.string()},
          {"fps", rate}};
}

nlohmann::json runEmulate(const Args& a) {
  EmulatorRigSpec spec;
  spec.count = static_cast<int>(a.wholeNumber("count", 1, 64));
  spec.basePort = static_cast<std::uint16_t>(a.wholeNumber("base-port", 0, 65535 - 64));
  spec.canon = a.has("canon");
  spec.scene = defaultEmulatorScene();
  spec.scene.subject = parseSubject(a.value("subject"));
  const std::vector<double> size = parseNumberList(a.value("size"), 'x', 2, "--size");
  spec.scene.subject.width = static_cast<int>(requireWholeNumber(size[0], 16, 8192, "--size"));
  spec.scene.subject.height = static_cast<int>(requireWholeNumber(size[1], 16, 8192, "--size"));
  spec.scene.effects = effectsOf(a);
  if (auto rig = a.get("rig")) spec.scene.rig = RigProfile::load(*rig);
  // "2:hang-after-bytes=1MB;5:card=10MB": faults by camera number (1-based).
  if (auto faults = a.get("faults"); faults && !faults->empty()) {
    std::stringstream in(*faults);
    for (std::string part; std::getline(in, part, ';');) {
      const auto colon = part.find(':');
      if (colon == std::string::npos)
        throw UsageError("--faults: expected CAMERA:SPEC;..., got '" + part + "'");
      const double k = requireWholeNumber(parseNumber(part.substr(0, colon), "--faults camera"), 1,
                                          spec.count, "--faults camera");
      spec.faults[static_cast<int>(k) - 1] = CameraFaults::parse(part.substr(colon + 1));
    }
  }
  spec.led = a.has("led");
  spec.log = [](const std::string& m) { std::cerr << "skinstudio: " << m << "\n"; };
  EmulatorRig rig(spec);
  struct sigaction action {};
  action.sa_handler = onStopSignal;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  const auto announcement = capture::emulatorAnnouncementPath();
  std::filesystem::create_directories(announcement.parent_path());
  nlohmann::json j = {{"format", "skinstudio-camera-emulators"},
                      {"version", 1},
                      {"pid", ::getpid()},
                      {"ports", rig.ports()},
                      {"led", rig.ledDevice()}};
  writeFileAtomic(announcement, jsonText(j, 2) + "\n");
  // The ports alone on stdout, first, one per line, so that scripts can read them.
  for (const auto& p : rig.ports()) std::cout << p << "\n";
  std::cout.flush();
  std::cerr << "skinstudio: " << spec.count << (spec.canon ? " Canon EOS 800D" : " generic PTP")
            << " camera emulator(s) on 127.0.0.1"
            << (spec.led ? ", LED controller emulator on " + rig.ledDevice() : std::string())
            << "; announced in " << announcement.string() << "; Ctrl-C stops\n";
  while (!gStop) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::error_code ignored;
  std::filesystem::remove(announcement, ignored);
  return {{"ports", rig.ports()}, {"stopped", true}};
}

}  // namespace

std::vector<Command> cameraCommands() {
  // The executable links the emulators: the rig connection may start the emulated rig.
  camera::registerEmulatorRig();
  std::vector<Command> out;
  out.push_back(
      {{"camera", "emulate"},
       "serve PTP/IP camera emulators on loopback that photograph the simulated subject",
       "",
       "Each camera has its own serial number (EMU800D0001, ...) and viewpoint, and "
       "renders the subject under the light the sphere shows while its shutter is open. "
       "With --led the LED controller emulator runs too: its presets light the shots "
       "and its camera outputs fire the shutters (hardware triggering). Faults by "
       "camera number: '2:hang-after-bytes=1MB;5:card=10MB;3:rate=2MB/s'.",
       {{"count", "N", "cameras", std::to_string(EmulatorRigSpec{}.count)},
        {"base-port", "P", "camera i listens on P+i-1 (0: free ports)", "15741"},
        {"canon", "", "Canon EOS vendor extension (remote release, GetEvent)", ""},
        {"subject", "face|patch|maps:FILE", "what the cameras see", "face"},
        {"size", "WxH", "the rendered frame (each camera sees 8/9 of its width)", "600x400"},
        {"effects", "LIST", "simulator effects (docs/simulator.md)", "noise,clipping"},
        {"led", "", "also emulate the LED controller on a pseudo-terminal", ""},
        {"faults", "LIST", "faults to inject", ""},
        kRig},
       0,
       0,
       runEmulate,
       [](const nlohmann::json&) { return std::string("stopped\n"); }});
  out.push_back({{"camera", "list"},
                 "the cameras found (USB and PTP/IP), with serial numbers and names",
                 "",
                 "",
                 {kCameraPorts, kEmulated, kCaptureTarget, kCallTimeout},
                 0,
                 0,
                 runList,
                 listText});
  out.push_back({{"camera", "name"},
                 "give the camera with this serial number a name (persisted)",
                 "SERIAL NAME",
                 "Names are kept in $XDG_CONFIG_HOME/skinstudio/cameras.json and used in file "
                 "names.",
                 {},
                 2,
                 2,
                 runName,
                 [](const nlohmann::json& r) {
                   return r["serial"].get<std::string>() + " is now " +
                          r["name"].get<std::string>() + "\n";
                 }});
  out.push_back({{"camera", "config"},
                 "set settings on every camera and read them back; get or list settings",
                 "",
                 "KEY is a libgphoto2 setting name: iso, shutterspeed, aperture (Canon) or "
                 "f-number (generic), whitebalance, imageformat (Canon), capturetarget. Every "
                 "camera reads back what it took; a mismatch is reported per camera.",
                 {{"set", "KEY=VALUE,...", "settings to apply to every camera", ""},
                  {"get", "KEY,...", "settings to print per camera", ""},
                  {"list", "", "the first camera's setting names", ""},
                  kCameraPorts,
                  kEmulated,
                  kCaptureTarget,
                  kCallTimeout},
                 0,
                 0,
                 runConfig,
                 configText});
  out.push_back(
      {{"camera", "capture"},
       "fire every camera once and download the files with checksums",
       "",
       "Software trigger: every camera's remote release at one instant, timed per "
       "camera. Hardware trigger: the LED controller's sequence recalls --preset and "
       "fires the camera outputs; X-sync times come back per camera. Files are "
       "<camera>-<name on camera>, with capture.json (SHA-256 per file); a camera that "
       "fails is reported and the others' files are kept.",
       {{"all", "", "every camera (required)", ""},
        {"trigger", "software|hardware", "how the cameras are fired", "software"},
        {"preset", "d65m|d65m-blue", "hardware trigger: the light during the shot", "d65m"},
        {"files", "1|2", "files per shot (2 for RAW+JPEG)", "1"},
        {"keep-on-card", "", "do not delete downloaded files from the cards", ""},
        {"output", "DIR", "a new folder for the files", "", 'o'},
        kLedPort,
        kRig,
        kCameraPorts,
        kEmulated,
        kCaptureTarget,
        kCallTimeout},
       0,
       0,
       runCapture,
       captureText});
  out.push_back({{"camera", "liveview"},
                 "save live-view frames of one camera",
                 "",
                 "",
                 {{"camera", "NAME|SERIAL", "which camera", ""},
                  {"frames", "N", "frames to save", "10"},
                  {"fps", "F", "at most this many frames per second", "10"},
                  {"output", "DIR", "a new or empty folder", "", 'o'},
                  kCameraPorts,
                  kEmulated,
                  kCaptureTarget,
                  kCallTimeout},
                 0,
                 0,
                 runLiveView,
                 [](const nlohmann::json& r) {
                   return concat(r["frames"].size(), " frame(s) of ",
                                 r["camera"].get<std::string>(), " in ",
                                 r["output"].get<std::string>(), " at ",
                                 formatNumber(r["fps"].get<double>(), 3), " fps\n");
                 }});
  return out;
}

}  // namespace skin::cli
